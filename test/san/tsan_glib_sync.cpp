// Linked into the ThreadSanitizer builds only (SAN=thread, test/san/san.mk): tells TSan about
// the GLib locks liblcm synchronises with, which TSan cannot see by itself.
//
// GLib 2.74 implements GMutex and GCond with futexes and its own inline atomics, in a library
// that is not instrumented, so a value handed from one thread to another under a GMutex looks
// unsynchronised to TSan (docs/sanitizers.md: the same hand-off under a pthread mutex is clean,
// under a GMutex it is reported). liblcm 1.3.1 hands every message of
// the memq:// provider from the publishing thread to the dispatching one that way (a GQueue
// under a GMutex; its notify pipe, which TSan does see, is written only for the first message
// of a burst), so each message a recorder thread dispatched was reported as a race with its
// allocation by the publisher (test_event_log). The functions below are the ones liblcm imports;
// each calls GLib's own and adds the acquire or release the lock performs.
//
// GStaticRecMutex (liblcm's handler and receive locks) is a pthread mutex TSan does see, but
// GLib creates it on first lock and publishes the pointer with its own atomics: the thread that
// locked second was reported reading the mutex another thread had allocated (test_lcm_processes,
// the first lock from liblcm's receive thread). g_static_rec_mutex_init creates it at once, in
// the thread that initialises it, before the lcm_t reaches any other thread.
#include <dlfcn.h>
#include <sanitizer/tsan_interface.h>

#include <cstdio>
#include <cstdlib>

namespace {

template <typename F>
F next_definition(const char* name) {
  void* f = dlsym(RTLD_NEXT, name);
  if (!f) {
    std::fprintf(stderr, "tsan_glib_sync: %s not found after the executable (is GLib linked?)\n", name);
    std::abort();
  }
  return reinterpret_cast<F>(f);
}

using LockFn = void (*)(void*);
using TryLockFn = int (*)(void*);
using WaitFn = void (*)(void*, void*);

}  // namespace

extern "C" {

void g_mutex_lock(void* mutex) {
  static const LockFn real = next_definition<LockFn>("g_mutex_lock");
  real(mutex);
  __tsan_acquire(mutex);
}

int g_mutex_trylock(void* mutex) {
  static const TryLockFn real = next_definition<TryLockFn>("g_mutex_trylock");
  const int locked = real(mutex);
  if (locked) __tsan_acquire(mutex);
  return locked;
}

void g_mutex_unlock(void* mutex) {
  static const LockFn real = next_definition<LockFn>("g_mutex_unlock");
  __tsan_release(mutex);
  real(mutex);
}

// The wait unlocks the mutex and locks it again before it returns.
void g_cond_wait(void* cond, void* mutex) {
  static const WaitFn real = next_definition<WaitFn>("g_cond_wait");
  __tsan_release(mutex);
  real(cond, mutex);
  __tsan_acquire(mutex);
}

void g_static_rec_mutex_init(void* mutex) {
  static const LockFn real_init = next_definition<LockFn>("g_static_rec_mutex_init");
  static const LockFn real_lock = next_definition<LockFn>("g_static_rec_mutex_lock");
  static const LockFn real_unlock = next_definition<LockFn>("g_static_rec_mutex_unlock");
  real_init(mutex);
  real_lock(mutex);  // creates the pthread mutex now, in this thread
  real_unlock(mutex);
}

}  // extern "C"
