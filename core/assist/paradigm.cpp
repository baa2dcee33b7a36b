#include "core/assist/paradigm.h"

#include <cstring>

#include "core/assist/shared_mapping.h"
#include "core/assist/shared_vf.h"
#include "core/assist/supervised.h"
#include "core/assist/telemanipulation.h"

namespace suture {

namespace {

constexpr const char* kNames[] = {"telemanipulation", "supervised", "shared_vf", "shared_mapping"};
static_assert(sizeof(kNames) / sizeof(kNames[0]) == static_cast<int>(ParadigmKind::kCount), "one name per paradigm");

const ParadigmOps kOps[] = {
    {ParadigmKind::kTelemanipulation, kNames[0],
     [](ParadigmMemory* m) { telemanipulation_reset(&m->telemanipulation); },
     [](const ParadigmParams& p, const StitchPlan&, const PairState& s, ParadigmMemory* m) {
       telemanipulation_engage(p.telemanipulation, s, &m->telemanipulation);
     },
     [](const ParadigmParams& p, const StitchPlan&, const PairState& s, ParadigmMemory* m) {
       return telemanipulation_step(p.telemanipulation, s, &m->telemanipulation);
     }},
    {ParadigmKind::kSupervised, kNames[1],
     [](ParadigmMemory* m) { supervised_reset(&m->supervised); },
     [](const ParadigmParams& p, const StitchPlan&, const PairState& s, ParadigmMemory* m) {
       supervised_engage(p.supervised, s, &m->supervised);
     },
     [](const ParadigmParams& p, const StitchPlan& plan, const PairState& s, ParadigmMemory* m) {
       return supervised_step(p.supervised, plan, s, &m->supervised);
     }},
    {ParadigmKind::kSharedVirtualFixture, kNames[2],
     [](ParadigmMemory* m) { shared_vf_reset(&m->shared_vf); },
     [](const ParadigmParams& p, const StitchPlan& plan, const PairState& s, ParadigmMemory* m) {
       shared_vf_engage(p.shared_vf, plan, s, &m->shared_vf);
     },
     [](const ParadigmParams& p, const StitchPlan& plan, const PairState& s, ParadigmMemory* m) {
       return shared_vf_step(p.shared_vf, plan, s, &m->shared_vf);
     }},
    {ParadigmKind::kSharedMapping, kNames[3],
     [](ParadigmMemory* m) { shared_mapping_reset(&m->shared_mapping); },
     [](const ParadigmParams& p, const StitchPlan&, const PairState& s, ParadigmMemory* m) {
       shared_mapping_engage(p.shared_mapping, s, &m->shared_mapping);
     },
     [](const ParadigmParams& p, const StitchPlan& plan, const PairState& s, ParadigmMemory* m) {
       return shared_mapping_step(p.shared_mapping, plan, s, &m->shared_mapping);
     }},
};
static_assert(sizeof(kOps) / sizeof(kOps[0]) == static_cast<int>(ParadigmKind::kCount), "one entry per paradigm");

}  // namespace

const char* paradigm_name(ParadigmKind kind) {
  const int i = static_cast<int>(kind);
  return i >= 0 && i < static_cast<int>(ParadigmKind::kCount) ? kNames[i] : "unknown";
}

bool paradigm_from_name(const char* name, ParadigmKind* kind) {
  if (name == nullptr) return false;
  for (int i = 0; i < static_cast<int>(ParadigmKind::kCount); ++i) {
    if (std::strcmp(name, kNames[i]) == 0) {
      *kind = static_cast<ParadigmKind>(i);
      return true;
    }
  }
  return false;
}

const ParadigmOps& paradigm_ops(ParadigmKind kind) {
  const int i = static_cast<int>(kind);
  return kOps[i >= 0 && i < static_cast<int>(ParadigmKind::kCount) ? i : 0];
}

}  // namespace suture
