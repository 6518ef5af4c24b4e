// The one way dmt's browser tests start Chromium: headless, offline-quiet, from a spec that
// names the binary and the viewport.
const { chromium } = require("playwright-core");

async function open(spec) {
  const browser = await chromium.launch({
    executablePath: spec.chromium,
    args: ["--no-sandbox", "--disable-gpu", "--disable-background-networking",
           "--disable-component-update", "--disable-sync", "--no-first-run"],
  });
  const page = await browser.newPage({ viewport: { width: spec.width, height: spec.height } });
  return { browser, page };
}

module.exports = { open };
