// The studio's whole flow in Chromium, as a user does it, for tests/test_studio_browser.py.
// Usage: node studio.js SPEC.json  where SPEC = {chromium, url, out, clip, iterations}.
// Writes screenshots (OUT/studio-*.png), the downloaded Lottie (OUT/sketch.json) and
// OUT/report.json: how many different live pictures were seen, every request, every error.
const fs = require("fs");
const path = require("path");
const crypto = require("crypto");
const { open, watch } = require("./browser");

async function drag(page, from, to) {
  const box = await page.locator("#draw").boundingBox();
  const at = ([x, y]) => [box.x + x * box.width, box.y + y * box.height];
  await page.mouse.move(...at(from));
  await page.mouse.down();
  await page.mouse.move(...at(to), { steps: 8 });
  await page.mouse.up();
}

async function clickAt(page, where) {
  const box = await page.locator("#draw").boundingBox();
  await page.mouse.click(box.x + where[0] * box.width, box.y + where[1] * box.height);
}

async function statusSays(page, text, timeout = 60000) {
  try {
    await page.waitForFunction((t) => document.getElementById("status").textContent.includes(t),
                               text, { timeout });
  } catch (error) {  // say what the page said instead
    const said = await page.locator("#status").textContent();
    throw new Error(`waited for "${text}", the page says "${said}"`);
  }
}

(async () => {
  const spec = JSON.parse(fs.readFileSync(process.argv[2], "utf8"));
  const { browser, page } = await open({ ...spec, width: 1400, height: 900 });
  const seen = watch(page);
  const refused = [];
  page.on("response", (response) => {
    if (response.status() >= 400) refused.push(`${response.status()} ${response.url()}`);
  });
  const shot = (name) => page.screenshot({ path: path.join(spec.out, `studio-${name}.png`) });

  await page.goto(spec.url);
  await page.locator(`#available button[data-path$="${spec.clip}"]`).click();
  await statusSays(page, "opened");
  await page.waitForFunction(() => document.getElementById("frame").complete &&
                             document.getElementById("frame").naturalWidth > 0);
  await drag(page, [0.1, 0.26], [0.73, 0.75]);                  // the object's box
  await page.locator("input[name=tool][value=on]").check();
  await clickAt(page, [0.42, 0.5]);                              // a click on it
  await shot("1-box");
  await page.locator("#find").click();
  await statusSays(page, "masks found");
  await page.waitForFunction(() => [...document.querySelectorAll("#strip img")]
    .every((image) => image.complete && image.naturalWidth > 0));
  await shot("2-masks");
  const inked = async () => {                                     // frame 4's mask, in pixels
    const src = (await page.locator("#mask-over").getAttribute("src"))
      .replace("view=tint", "view=mask");
    return page.evaluate(async (url) => {
      const image = new Image();
      image.src = url + "&t=" + Date.now();
      await image.decode();
      const canvas = Object.assign(document.createElement("canvas"),
                                   { width: image.width, height: image.height });
      const g = canvas.getContext("2d");
      g.drawImage(image, 0, 0);
      return g.getImageData(0, 0, image.width, image.height).data
        .filter((v, i) => i % 4 === 0 && v > 127).length;
    }, src);
  };
  // A click answers with a mask the user can see change: - on the body cuts it there.
  const picked = await inked();
  await page.locator("input[name=tool][value=off]").check();
  await clickAt(page, [0.42, 0.5]);                              // where the + click was
  await page.locator("#correct").click();
  await statusSays(page, "corrected");
  const clickCut = picked - await inked();
  // Clicks that contradict each other are refused, and the page says so.
  await page.locator("input[name=tool][value=on]").check();
  await clickAt(page, [0.45, 0.5]);
  await page.locator("input[name=tool][value=off]").check();
  await clickAt(page, [0.45, 0.5]);
  await page.locator("#correct").click();
  await statusSays(page, "contradict each other");
  const contradiction = await page.locator("#status").textContent();
  await page.locator("#clear").click();

  await page.locator("#scrub").evaluate((range) => {            // correct frame 4 by brush
    range.value = "4";
    range.dispatchEvent(new Event("input"));
  });
  await page.locator("input[name=tool][value=brush]").check();
  await drag(page, [0.12, 0.52], [0.26, 0.55]);                 // over the fish's tail
  await page.locator("#correct").click();
  await statusSays(page, "corrected");
  await shot("3-corrected");
  const before = await inked();
  await page.locator("input[name=tool][value=erase]").check();   // erase the tail again
  await drag(page, [0.1, 0.5], [0.3, 0.56]);
  await page.locator("#correct").click();
  await statusSays(page, "corrected");
  const erased = before - await inked();

  await page.locator("input[name=iterations]").fill(String(spec.iterations));
  await page.locator("input[name=size]").fill("64");
  await page.locator("input[name=strokes]").fill("8");
  await page.locator("#start").click();
  const pictures = new Set();
  let running = true;
  while (running) {
    await page.waitForTimeout(600);
    const drawn = await page.locator("#sketch").evaluate((image) => image.complete &&
                                                         image.naturalWidth > 0);
    if (drawn) {
      const picture = await page.locator("#sketch").screenshot();
      pictures.add(crypto.createHash("sha1").update(picture).digest("hex"));
      if (pictures.size === 2) await shot("4-running");
    }
    const status = await page.locator("#status").textContent();
    running = !/: (done|failed|stopped)/.test(status);
    if (/failed/.test(status)) throw new Error(status);
  }
  await page.waitForTimeout(1200);  // the finished sketch
  await page.locator("#exporter").selectOption("lottie");
  await page.locator("#export").click();
  await statusSays(page, "exported");
  const href = await page.locator("#download").getAttribute("href");
  const text = await page.evaluate((url) => fetch(url).then((r) => r.text()), href);
  fs.writeFileSync(path.join(spec.out, "sketch.json"), text);
  await shot("5-exported");

  await page.locator("input[name=strokes]").fill("16");           // a second run, compared
  await page.locator("input[name=iterations]").fill(String(Math.round(spec.iterations / 2)));
  await page.locator("#start").click();
  await page.waitForFunction(() => /run-002: done/.test(
    document.getElementById("status").textContent), null, { timeout: 120000 });
  await page.waitForFunction(() => document.querySelectorAll("#runs tbody tr").length === 2);
  for (const box of await page.locator("#runs tbody input[type=checkbox]").all()) await box.check();
  await page.locator("#compare").click();
  await statusSays(page, "compared");
  await page.waitForFunction(() => [...document.querySelectorAll("#pair img")]
    .every((image) => image.complete && image.naturalWidth > 0));
  await page.waitForTimeout(500);
  await shot("6-compare");
  const compared = await page.locator("#measures tbody tr").count();

  const more = Math.round(spec.iterations / 2) + 10;               // go on: 10 more iterations
  await page.locator("input[name=iterations]").fill(String(more));
  await page.locator("#resume").click();
  await page.waitForFunction((n) => new RegExp(`run-002: done.* ${n}/${n}`).test(
    document.getElementById("status").textContent), more, { timeout: 120000 });
  const resumed = +/ (\d+)\/\d+/.exec(await page.locator("#status").textContent())[1];
  fs.writeFileSync(path.join(spec.out, "report.json"), JSON.stringify({
    pictures: pictures.size, requests: seen.requests, errors: seen.errors, refused, compared,
    erased, resumed, clickCut, contradiction }));
  await browser.close();
})().catch((error) => { console.error(error); process.exit(1); });
