// Opens a dmt report page in Chromium, for tests/test_report.py.
// Usage: node report.js SPEC.json  where SPEC = {chromium, url, out, frame, width, height}:
// load the page, wait for it to be ready, show `frame`, screenshot the page to `out`, and print
// JSON {requests: [every URL the page asked for], frame, count, errors, sketch and video boxes
// [x, y, width, height] in page pixels}.
const fs = require("fs");
const { open, watch } = require("./browser");

(async () => {
  const spec = JSON.parse(fs.readFileSync(process.argv[2], "utf8"));
  const { browser, page } = await open(spec);
  const { requests, errors } = watch(page);
  await page.goto(spec.url);
  await page.waitForFunction(() => window.__ready === true, null, { timeout: 15000 });
  await page.evaluate((k) => window.dmtReport.show(k), spec.frame);
  await page.waitForTimeout(100);
  const state = await page.evaluate(() => {
    const box = (id) => { const r = document.getElementById(id).getBoundingClientRect();
                          return [r.x, r.y, r.width, r.height]; };
    return { frame: window.dmtReport.frame(), count: window.dmtReport.count,
             sketch: box("sketch"), video: box("video") };
  });
  await page.screenshot({ path: spec.out, fullPage: true });
  await browser.close();
  console.log(JSON.stringify({ requests, errors, ...state }));
})().catch((error) => { console.error(error); process.exit(1); });
