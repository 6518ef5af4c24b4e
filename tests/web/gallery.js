// Opens a dmt batch gallery (OUTROOT/index.html) in Chromium, for tests/test_batch.py.
// Usage: node gallery.js SPEC.json  where SPEC = {chromium, url, width, height}: load the page
// and print JSON {requests: [every URL it asked for], errors, clips: [{name, images: [natural
// widths], failed}]}.
const fs = require("fs");
const { open, watch } = require("./browser");

(async () => {
  const spec = JSON.parse(fs.readFileSync(process.argv[2], "utf8"));
  const { browser, page } = await open(spec);
  const { requests, errors } = watch(page);
  await page.goto(spec.url);
  await page.waitForFunction(() => [...document.images].every((image) => image.complete));
  const clips = await page.evaluate(() => [...document.querySelectorAll(".clip")].map((card) => ({
    name: card.dataset.clip,
    images: [...card.querySelectorAll("img")].map((image) => image.naturalWidth),
    failed: card.classList.contains("failed"),
  })));
  await browser.close();
  console.log(JSON.stringify({ requests, errors, clips }));
})().catch((error) => { console.error(error); process.exit(1); });
