// The submit form shows each field's help — its description (the spec field's docstring, through
// the OpenAPI schema) and its bounds — as visible text, in Debian's headless Chromium against a
// real `alec serve`.
//
//   ALEC_URL=http://127.0.0.1:PORT ALEC_TOKEN=… node tests/frontend/form_help.mjs
//
// tests/frontend/test_dashboard_e2e.py starts the server and runs this. A screenshot of the form
// with the controller spec open goes to $ALEC_SCREENSHOTS (default artifacts/screenshots).
// Exit status 0 = pass.
import { mkdirSync } from 'node:fs';
import { join, resolve } from 'node:path';
import { checks, dashboardOrigin, launch, repoDir } from './lib.mjs';

const API = process.env.ALEC_URL;
if (!API) {
  console.error('set ALEC_URL (a running `alec serve`)');
  process.exit(2);
}
const SHOTS = resolve(repoDir, process.env.ALEC_SCREENSHOTS ?? 'artifacts/screenshots');
mkdirSync(SHOTS, { recursive: true });

const { check, failures } = checks();
const [browser, dash] = [await launch(), await dashboardOrigin(API)];
const page = await browser.context.newPage();
const pageErrors = [];
page.on('pageerror', (e) => pageErrors.push(e.message));

/** The help under a field as the user sees it: visible, and its rendered text. */
async function visibleHelp(key) {
  const help = page.locator(`form.submit-form [data-help-for="${key}"]`);
  await help.waitFor({ state: 'visible', timeout: 10_000 });
  return (await help.innerText()).replace(/\s+/g, ' ').trim();
}

try {
  await page.goto(`${dash.url}/#/`);
  await page.locator('form.submit-form [name="preset"] option[value="ebii"]').waitFor({ state: 'attached', timeout: 15_000 });
  await page.selectOption('[name="preset"]', 'ebii');

  // A top-level number: ExperimentCreate's docstring and bounds.
  const trials = await visibleHelp('trials');
  check(trials.startsWith('Independent trials'), `trials shows its description: "${trials}"`);
  check(trials.includes('Range: ≥ 1, ≤ 10,000.'), `trials shows its bounds: "${trials}"`);

  // A controller spec field: QNetSpec.temperature's docstring and bounds, once the spec is open.
  await page.click('details.spec > summary');
  const field = page.locator('form.submit-form [data-field="controller.qnet.temperature"]');
  await field.scrollIntoViewIfNeeded();
  const temperature = await visibleHelp('controller.qnet.temperature');
  check(temperature.includes('Boltzmann–Gibbs temperature T'), `temperature shows its description: "${temperature.slice(0, 80)}…"`);
  check(temperature.endsWith('Range: > 0, ≤ 100.'), `temperature shows its bounds: "…${temperature.slice(-40)}"`);
  const described = await page.getAttribute('[name="controller.qnet.temperature"]', 'aria-describedby');
  check((described ?? '').split(' ').includes('help-controller-qnet-temperature'), `the input is described by its help (aria-describedby="${described}")`);
  const box = await field.boundingBox();
  check(box !== null && box.height > 0, 'the temperature field is on screen');

  // Every controller field the schema documents shows its help.
  const missing = await page.evaluate(() => [...document.querySelectorAll('form.submit-form [data-field^="controller."]')]
    .filter((w) => !w.querySelector('.field-help .field-description')).map((w) => w.dataset.field));
  check(missing.length === 0, `every controller field shows a description${missing.length ? `; missing: ${missing.join(', ')}` : ''}`);

  await field.screenshot({ path: join(SHOTS, 'form-help-temperature.png') });
  await page.locator('form.submit-form').screenshot({ path: join(SHOTS, 'form-help.png') });
  console.log(`screenshots in ${SHOTS}: form-help.png, form-help-temperature.png`);
  check(pageErrors.length === 0, `no page errors${pageErrors.length ? `: ${pageErrors.join(' | ')}` : ''}`);
} catch (err) {
  failures.push(String(err?.stack ?? err));
  console.error(err);
} finally {
  await browser.close();
  await dash.close();
}
console.log(failures.length ? `${failures.length} FAILED:\n  ${failures.join('\n  ')}` : 'all checks passed');
process.exit(failures.length ? 1 : 0);
