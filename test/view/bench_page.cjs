// Loads the page of `suture view` in headless Chromium for S seconds and prints, as JSON, the
// page's publish-to-render latencies (render wall time minus the LCM message's timestamp_ns, for
// each /joints it drew) and bridge-to-render latencies, and its frame rate.
// usage: node bench_page.cjs --url URL --from EPOCH_S --until EPOCH_S --out FILE
// (measures from EPOCH_S or the page's load, whichever is later, to the other EPOCH_S)
"use strict";
const fs = require("fs");
const os = require("os");
const path = require("path");
const { chromium } = require("playwright-core");

const args = {};
for (let i = 2; i < process.argv.length; i++) args[process.argv[i].replace(/^--/, "")] = process.argv[++i];
(async () => {
  const profile = fs.mkdtempSync(path.join(os.tmpdir(), "suture-view-bench-"));
  const browser = await chromium.launchPersistentContext(profile, {
    executablePath: process.env.CHROMIUM || "/usr/bin/chromium",
    headless: true,
    viewport: { width: 960, height: 540 },
    args: ["--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run", "--disable-background-networking",
      "--disable-component-update", "--disable-sync", "--enable-unsafe-swiftshader", "--use-angle=swiftshader"],
  });
  const page = browser.pages()[0] || (await browser.newPage());
  await page.goto(args.url);
  await page.waitForFunction(() => window.sutureView && window.sutureView.robotsLoaded.PSM1 && window.sutureView.robotsLoaded.PSM2,
    null, { timeout: 30000 });
  // Start counting once the page is up and the window has begun.
  await page.waitForTimeout(Math.max(0, Number(args.from) * 1000 - Date.now()));
  await page.evaluate(() => { window.sutureView.latency.publishMs.length = 0; window.sutureView.latency.bridgeMs.length = 0;
    window.sutureView.counts.renders = 0; });
  const t0 = Date.now();
  await page.waitForTimeout(Math.max(0, Number(args.until) * 1000 - Date.now()));
  const r = await page.evaluate(() => ({ latency: window.sutureView.latency, renders: window.sutureView.counts.renders }));
  r.seconds = (Date.now() - t0) / 1000;
  fs.writeFileSync(args.out, JSON.stringify(r));
  await browser.close();
  fs.rmSync(profile, { recursive: true, force: true });
})().catch((e) => { console.error(e); process.exit(1); });
