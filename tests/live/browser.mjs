// Drive Debian's Chromium through playwright-core against a live view page and report what a
// person would see, as one JSON line on stdout.
//
//   node tests/live/browser.mjs URL [--screenshot FILE] [--wait-ms 3000] [--timeout-ms 60000]
//
// Reports: the pose text twice (`#alec-live-pose`, `wait-ms` apart), the rule table (count, rows,
// highlighted rows and caption, read from one rendering), the HTTP status of the page, console
// errors.
import { mkdtempSync, rmSync } from "node:fs";
import { createRequire } from "node:module";
import { tmpdir } from "node:os";
import { dirname, join } from "node:path";
import { fileURLToPath } from "node:url";

// playwright-core comes from the dashboard's node_modules (`make setup-frontend`).
const here = dirname(fileURLToPath(import.meta.url));
const require = createRequire(join(here, "..", "..", "frontend", "package.json"));
const { chromium } = require("playwright-core");

const args = process.argv.slice(2);
const url = args[0];
const opt = (name, dflt) => {
  const i = args.indexOf(name);
  return i >= 0 ? args[i + 1] : dflt;
};
const screenshot = opt("--screenshot", null);
const waitMs = Number(opt("--wait-ms", "2000"));
const timeoutMs = Number(opt("--timeout-ms", "60000"));

const userDataDir = mkdtempSync(join(tmpdir(), "alec-live-chromium-"));
const context = await chromium.launchPersistentContext(userDataDir, {
  executablePath: process.env.CHROMIUM || "/usr/bin/chromium",
  headless: true,
  viewport: { width: 1600, height: 1000 },
  args: [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--use-gl=swiftshader",
    "--enable-unsafe-swiftshader",
  ],
});
const result = { url, errors: [] };
try {
  const page = context.pages()[0] ?? (await context.newPage());
  page.on("pageerror", (e) => result.errors.push(String(e)));
  const response = await page.goto(url, { waitUntil: "domcontentloaded", timeout: timeoutMs });
  result.status = response ? response.status() : null;
  result.finalUrl = page.url();
  if (result.status === 200) {
    const pose = page.locator("#alec-live-pose");
    await page.waitForFunction(
      () => {
        const el = document.querySelector("#alec-live-pose");
        return el && el.textContent.includes("mm");
      },
      null,
      { timeout: timeoutMs },
    );
    result.pose1 = (await pose.textContent()).trim();
    // Headless Chromium renders WebGL in software; viser says so in a toast: close it.
    await page
      .locator(".mantine-Notification-root", { hasText: "Software WebGL" })
      .locator("button")
      .first()
      .click({ timeout: 5000 })
      .catch(() => {});

    await page.waitForTimeout(waitMs);
    result.pose2 = (await pose.textContent()).trim();
    result.behaviour = (await page.locator("#alec-live-behaviour").first().textContent())?.trim();
    if (screenshot) await page.screenshot({ path: screenshot });
    // The rule table lives in the right-hand panel's "Rules" tab.
    await page.getByRole("tab", { name: "Rules" }).first().click();
    const rules = page.locator("#alec-live-rules").first();
    await rules.waitFor({ timeout: timeoutMs });
    // The replay keeps running and re-renders the table, and the rule count can go down and
    // back up (deletion, then extraction): the count, its rows and the highlighted rows are read
    // in one evaluation of one rendered table, so they always belong to the same rendering.
    const table = await rules.evaluate((el) => ({
      rules: Number(el.getAttribute("data-rules") ?? "-1"),
      ruleRows: el.querySelectorAll("tr.alec-rule").length,
      matching: el.querySelectorAll('tr.alec-rule[data-matches="true"]').length,
      header: el.firstElementChild?.textContent ?? "",
    }));
    Object.assign(result, table);
    if (screenshot) await page.screenshot({ path: screenshot.replace(/\.png$/, "-rules.png") });
  }
} catch (e) {
  result.failure = String(e);
} finally {
  await context.close();
  rmSync(userDataDir, { recursive: true, force: true });
}
process.stdout.write(JSON.stringify(result) + "\n");
