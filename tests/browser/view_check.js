// Open an `arm view` page in headless Chromium (Debian's, through playwright-core), as a person
// would: wait for the 3-D view, move the scrubber, read the arm's pose from the page's plot data,
// press play, and take a screenshot. Prints one JSON object; exit 1 if the page did not start.
//   node view_check.js PAGE.html SCREENSHOT.png [PAGE.html SCREENSHOT.png ...]   (CHROMIUM=/usr/bin/chromium)
const path = require("path");
const { chromium } = require("playwright-core");

async function check(browser, page_file, shot) {
  const out = { console_errors: [], page_errors: [], requests: [] };
  const page = await browser.newPage({ viewport: { width: 1400, height: 850 } });
  try {
    page.on("console", (m) => { if (m.type() === "error") out.console_errors.push(m.text()); });
    page.on("pageerror", (e) => out.page_errors.push(String(e)));
    page.on("request", (r) => { if (!r.url().startsWith("file:") && !r.url().startsWith("data:") && !r.url().startsWith("blob:")) out.requests.push(r.url()); });
    await page.goto("file://" + path.resolve(page_file));
    await page.waitForFunction(() => window.armView && window.armView.ready, null, { timeout: 120000 });
    const pose = () => page.evaluate(() => {
      const v = window.armView, gd = v.gd;
      const arm = gd.data.filter((t) => t.legendgroup === "arm" && t.name !== "joints").map((t) => [t.x, t.y, t.z]);
      return { frame: v.frame, arm, tool: gd.data.find((t) => t.name === "tool point"),
               line: document.getElementById("line").textContent, time: document.getElementById("time").textContent,
               deviation: document.getElementById("deviation").textContent,
               highlighted: (document.querySelector("#source .current") || {}).id || null,
               objects: gd.data.find((t) => t.name === "cubes, knob").x.length };
    });
    out.frames = await page.evaluate(() => window.armView.data.frames.t.length);
    out.start = await pose();
    // move the scrubber the way a hand does: set its value and send the input event it sends
    out.target = Math.floor(out.frames * 0.45);
    await page.$eval("#scrubber", (el, f) => { el.value = String(f); el.dispatchEvent(new Event("input", { bubbles: true })); }, out.target);
    out.scrubbed = await pose();
    out.failing = await page.evaluate(() => { const b = document.getElementById("failing");
                                              return b.style.display === "block" ? b.textContent : null; });
    await page.screenshot({ path: shot });
    // the keyboard: a frame on with the right arrow, back with the left, the end with End
    await page.mouse.click(5, 5);  // the page, not the scrubber, has the focus
    await page.keyboard.press("ArrowRight");
    out.right = await page.evaluate(() => window.armView.frame);
    await page.keyboard.press("ArrowLeft");
    out.left = await page.evaluate(() => window.armView.frame);
    await page.keyboard.press("End");
    out.end = await page.evaluate(() => window.armView.frame);
    await page.keyboard.press("Home");
    out.home = await page.evaluate(() => window.armView.frame);
    await page.$eval("#scrubber", (el, f) => { el.value = String(f); el.dispatchEvent(new Event("input", { bubbles: true })); }, out.target);
    await page.click("#play");
    await page.waitForTimeout(1500);
    out.played = await pose();
    await page.click("#play");
  } finally {
    await page.close();
  }
  return out;
}

async function main(args) {
  const browser = await chromium.launch({
    executablePath: process.env.CHROMIUM || "/usr/bin/chromium",
    headless: true,
    args: ["--no-sandbox", "--disable-gpu", "--use-angle=swiftshader", "--enable-unsafe-swiftshader",
           "--disable-quic", "--no-first-run", "--disable-background-networking", "--disable-component-update",
           "--disable-sync"],
  });
  const results = {};
  try {
    for (let n = 0; n + 1 < args.length; n += 2) results[args[n]] = await check(browser, args[n], args[n + 1]);
  } finally {
    await browser.close();
  }
  process.stdout.write(JSON.stringify(results));
}

main(process.argv.slice(2)).catch((e) => { console.error(String(e)); process.exit(1); });
