// One screenshot of the operator console in headless Chromium (used by make demo-console's
// headless run, deploy/demo/console_demo.sh). Logs in with TOKEN, waits for WAIT_FOR, saves
// a full-page PNG to OUT and prints one summary line; exits non-zero if the state never came.
//   WAIT_FOR=recording  every tile live with a loaded thumbnail and per-camera counts, take recording
//   WAIT_FOR=takelog    take 001 in the take log with a frames line per camera
// Env: URL, TOKEN, OUT, WAIT_FOR, CHROMIUM, PLAYWRIGHT_CORE.
'use strict';
const fs = require('fs');
const os = require('os');
const path = require('path');
const { chromium } = require(process.env.PLAYWRIGHT_CORE);

(async () => {
  const profile = fs.mkdtempSync(path.join(os.tmpdir(), 'swimcap-chromium-'));
  const context = await chromium.launchPersistentContext(profile, {
    executablePath: process.env.CHROMIUM,
    headless: true,
    viewport: { width: 1180, height: 820 },
    args: ['--headless', '--no-sandbox', '--disable-gpu', '--disable-quic', '--no-first-run',
           '--disable-background-networking', '--disable-component-update', '--disable-sync'],
  });
  try {
    const page = context.pages()[0] || await context.newPage();
    await page.goto(process.env.URL);
    await page.waitForSelector('#login:not([hidden]) #token', { timeout: 10000 });
    await page.fill('#token', process.env.TOKEN);
    await page.click('#login-button');
    await page.waitForSelector('#console:not([hidden])', { timeout: 5000 });
    let summary;
    if (process.env.WAIT_FOR === 'takelog') {
      await page.waitForFunction(() => document.querySelectorAll('#take-log tr[data-take="001"] .log-cam').length > 0,
        null, { timeout: 15000 });
      summary = await page.$$eval('#take-log tr[data-take="001"] .log-node', (d) => d.map((x) => x.textContent).join('; '));
    } else {
      await page.waitForFunction(() => {
        const tiles = [...document.querySelectorAll('.cam')];
        return document.getElementById('take-state').textContent === 'recording' && tiles.length > 0 &&
          tiles.every((t) => t.classList.contains('streaming') && t.querySelector('.fps')) &&
          [...document.querySelectorAll('.cam img')].every((i) => i.complete && i.naturalWidth > 0);
      }, null, { timeout: 20000 });
      summary = (await page.$$eval('.cam', (t) => t.map((x) => x.dataset.camera + ' ' + x.querySelector('.fps').textContent +
        (x.classList.contains('drops-rising') ? ' DROPPING' : '')))).join(', ');
    }
    await page.screenshot({ path: process.env.OUT, fullPage: true });
    console.log(path.basename(process.env.OUT) + ': ' + summary);
  } finally {
    await context.close();
    fs.rmSync(profile, { recursive: true, force: true });
  }
})().catch((e) => { console.log('FAIL: screenshot ' + process.env.WAIT_FOR + ': ' + e.message); process.exit(1); });
