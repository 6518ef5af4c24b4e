// Screenshots of dmt exports in a real browser, for tests/test_browser.py.
// Usage: node shoot.js SPEC.json   where SPEC = {chromium, width, height, shots: [...]}
// and each shot is {url, out, seek?}: load url, wait for window.__ready (the Lottie player
// page sets it) or, with seek (seconds), pause the SVG's SMIL clock there; then screenshot.
const fs = require("fs");
const { open } = require("./browser");

(async () => {
  const spec = JSON.parse(fs.readFileSync(process.argv[2], "utf8"));
  const { browser, page } = await open(spec);
  for (const shot of spec.shots) {
    await page.goto(shot.url);
    if (shot.seek === undefined) {
      await page.waitForFunction(() => window.__ready === true, null, { timeout: 15000 });
    } else {
      await page.evaluate((t) => {
        const svg = document.documentElement;
        svg.pauseAnimations();
        svg.setCurrentTime(t);
      }, shot.seek);
      await page.waitForTimeout(50);
    }
    await page.screenshot({ path: shot.out, clip: { x: 0, y: 0, width: spec.width, height: spec.height } });
  }
  await browser.close();
})().catch((error) => { console.error(error); process.exit(1); });
