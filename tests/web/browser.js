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

// Collects every URL the page asks for (cut to 80 characters) and every script error or
// console error, for the tests that hold a page to loading nothing but itself.
function watch(page) {
  const requests = [], errors = [];
  page.on("request", (request) => requests.push(request.url().slice(0, 80)));
  page.on("pageerror", (error) => errors.push(String(error)));
  page.on("console", (message) => { if (message.type() === "error") errors.push(message.text()); });
  return { requests, errors };
}

module.exports = { open, watch };
