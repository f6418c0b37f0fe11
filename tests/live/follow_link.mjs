// Follow an experiment page's "Live view ↗" link (or open a live view address) in Debian's
// Chromium and report what the live view shows, as one JSON line on stdout.
//
//   node tests/live/follow_link.mjs BASE --experiment ID --trial I [--url PATH] [--screenshot FILE]
//   node tests/live/follow_link.mjs BASE --experiment ID --trials-table [--screenshot FILE]
//
// Without --url: opens BASE/#/experiments/ID, clicks the trial's "Live view ↗" (a new tab) and
// reads that tab. With --url: opens BASE + PATH directly. Reports the Experiment and Trial
// controls' values, the status line (step counter), where the replay started, the Plots tab's window line, the step and
// energy the plot's legend shows under the cursor at its left edge, and how many pixels of each
// series' colour each plot has drawn. It presses Pause before reading (unless the trial has finished), so the numbers agree.
import { mkdtempSync, rmSync } from "node:fs";
import { createRequire } from "node:module";
import { tmpdir } from "node:os";
import { dirname, join } from "node:path";
import { fileURLToPath } from "node:url";

const here = dirname(fileURLToPath(import.meta.url));
const require = createRequire(join(here, "..", "..", "frontend", "package.json"));
const { chromium } = require("playwright-core");

const args = process.argv.slice(2);
const base = args[0];
const opt = (name, dflt) => {
  const i = args.indexOf(name);
  return i >= 0 ? args[i + 1] : dflt;
};
const experiment = opt("--experiment", null);
const trial = opt("--trial", "0");
const path = opt("--url", null);
const screenshot = opt("--screenshot", null);
const waitMs = Number(opt("--wait-ms", "4000"));
const timeoutMs = Number(opt("--timeout-ms", "90000"));

/** Series colours of the Plots tab (live/panels.py), by plot title. */
const SERIES = {
  "homeostatic variables": { energy: [46, 125, 50], welfare: [21, 101, 192], activity: [142, 36, 170] },
  "their states": { energy: [46, 125, 50], welfare: [21, 101, 192], activity: [142, 36, 170] },
  "well-being φ (the reinforcement)": { phi: [216, 67, 21] },
};

const userDataDir = mkdtempSync(join(tmpdir(), "alec-live-chromium-"));
const context = await chromium.launchPersistentContext(userDataDir, {
  executablePath: process.env.CHROMIUM || "/usr/bin/chromium",
  headless: true,
  viewport: { width: 1440, height: 900 },
  args: ["--headless", "--no-sandbox", "--disable-gpu", "--no-first-run", "--use-gl=swiftshader",
    "--enable-unsafe-swiftshader", "--disable-background-networking"],
});
const result = { errors: [] };
let page = context.pages()[0] ?? (await context.newPage());
try {
  if (args.includes("--trials-table")) {
    // Only read the experiment page's trials table, as shown: headers and each row's cells.
    await page.goto(`${base}/#/experiments/${experiment}`, { timeout: timeoutMs });
    const table = page.locator('[data-testid="trials-table"]');
    await table.locator("tbody tr").first().waitFor({ timeout: timeoutMs });
    result.headers = (await table.locator("thead th").allInnerTexts()).map((s) => s.trim());
    result.rows = [];
    for (const row of await table.locator("tbody tr").all()) {
      result.rows.push((await row.locator("td").allInnerTexts()).map((s) => s.trim()));
    }
    if (screenshot) await page.screenshot({ path: screenshot, fullPage: true });
    throw null; // done: skip the live view
  }
  if (path) {
    await page.goto(base + path, { timeout: timeoutMs });
  } else {
    await page.goto(`${base}/#/experiments/${experiment}`, { timeout: timeoutMs });
    const link = page.locator(`tr[data-trial="${trial}"] a[data-action="live"]`);
    await link.waitFor({ timeout: timeoutMs });
    result.linkText = (await link.textContent()).trim();
    const [popup] = await Promise.all([context.waitForEvent("page"), link.click()]);
    page = popup;
  }
  page.on("pageerror", (e) => result.errors.push(String(e)));
  await page.waitForFunction(
    () => document.querySelector("#alec-live-pose")?.textContent.includes("mm"),
    null,
    { timeout: timeoutMs },
  );
  await page
    .locator(".mantine-Notification-root", { hasText: "Software WebGL" })
    .locator("button").first().click({ timeout: 5000 }).catch(() => {});
  // Let a rebuild of an imported trial's checkpoints and a seek finish, and the plot fill.
  await page.waitForFunction(
    () => !/seeking|rebuilding/.test(document.querySelector("#alec-live-pose")?.parentElement?.textContent),
    null,
    { timeout: timeoutMs },
  );
  await page.waitForTimeout(waitMs);
  // Pause, as a person would before reading the numbers: nothing moves while we read.
  const status = () => document.querySelector("#alec-live-pose")?.parentElement?.textContent ?? "";
  if (!(await page.evaluate(status)).includes("trial finished")) {
    await page.getByRole("button", { name: "Pause" }).first().click();
  }
  await page.waitForFunction(
    () => /paused|trial finished/.test(document.querySelector("#alec-live-pose")?.parentElement?.textContent),
    null,
    { timeout: timeoutMs },
  );
  result.url = page.url();
  result.experiment = await page.getByLabel("Experiment", { exact: true }).inputValue();
  result.trial = await page.getByLabel("Trial", { exact: true }).inputValue();
  result.status = (await page.locator("#alec-live-pose").locator("..").textContent()).trim();
  result.start = (await page.locator("#alec-live-start").textContent()).trim();
  result.window = (await page.locator("#alec-live-plot-window").textContent()).trim();
  result.plots = {};
  for (const [title, series] of Object.entries(SERIES)) {
    // The visible chart with this title (viser keeps a hidden copy for its expand dialog).
    const find = (t) => Array.from(document.querySelectorAll(".uplot")).find(
      (u) => u.querySelector(".u-title")?.textContent === t && u.getBoundingClientRect().width > 0);
    const box = await page.evaluate(`(${find})(${JSON.stringify(title)})?.querySelector(".u-over").getBoundingClientRect().toJSON()`);
    await page.mouse.move(box.x + 2, box.y + box.height / 2);
    await page.waitForTimeout(300);
    result.plots[title] = await page.evaluate(([findSrc, title, series]) => {
      const el = eval(findSrc)(title);
      const legend = Array.from(el.querySelectorAll(".u-legend .u-series")).map(
        (s) => s.textContent.replace(/\s+/g, " ").trim());
      const canvas = el.querySelector("canvas");
      const { data } = canvas.getContext("2d").getImageData(0, 0, canvas.width, canvas.height);
      const pixels = Object.fromEntries(Object.keys(series).map((k) => [k, 0]));
      for (let i = 0; i < data.length; i += 4) {
        for (const [k, [r, g, b]] of Object.entries(series)) {
          if (Math.abs(data[i] - r) < 12 && Math.abs(data[i + 1] - g) < 12 && Math.abs(data[i + 2] - b) < 12) pixels[k]++;
        }
      }
      return { legend, pixels };
    }, [`(${find})`, title, series]);
  }
  await page.mouse.move(0, 0);
  if (screenshot) await page.screenshot({ path: screenshot });
} catch (e) {
  if (e === null) {
    process.stdout.write(JSON.stringify(result) + "\n");
    await context.close();
    rmSync(userDataDir, { recursive: true, force: true });
    process.exit(0);
  }
  result.failure = String(e);
  result.url = page.url();
  result.text = (await page.locator("body").textContent().catch(() => "")).slice(0, 600);
  if (screenshot) await page.screenshot({ path: screenshot }).catch(() => {});
} finally {
  await context.close();
  rmSync(userDataDir, { recursive: true, force: true });
}
process.stdout.write(JSON.stringify(result) + "\n");
