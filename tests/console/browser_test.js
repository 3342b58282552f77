// Drives the operator console in headless Chromium (playwright-core, Debian chromium).
// Env: URL, TOKEN, SHOTS (screenshot folder), NODE2_PID (killed at the end to raise the
// "node missing" alert), CHROMIUM, PLAYWRIGHT_CORE. Prints "ok: ..." lines; exits non-zero
// on the first failed expectation.
'use strict';
const fs = require('fs');
const os = require('os');
const path = require('path');
const { chromium } = require(process.env.PLAYWRIGHT_CORE);

const URL = process.env.URL;
const shots = process.env.SHOTS;
const started = Date.now();  // each ok line says when (s since start): where a slow run spent its time
const ok = (what) => console.log('ok: ' + what + ' [' + ((Date.now() - started) / 1000).toFixed(1) + ' s]');

(async () => {
  const profile = fs.mkdtempSync(path.join(os.tmpdir(), 'swimcap-chromium-'));
  const context = await chromium.launchPersistentContext(profile, {
    executablePath: process.env.CHROMIUM,
    headless: true,
    viewport: { width: 1180, height: 820 },  // a 10-11" tablet in landscape
    args: ['--headless', '--no-sandbox', '--disable-gpu', '--disable-quic', '--no-first-run',
           '--disable-background-networking', '--disable-component-update', '--disable-sync'],
  });
  const page = context.pages()[0] || await context.newPage();
  const errors = [];
  page.on('pageerror', (e) => errors.push(String(e)));
  // Expected HTTP statuses (401 before login, 404 favicon) are logged as 'Failed to load resource'.
  page.on('console', (m) => { if (m.type() === 'error' && !m.text().startsWith('Failed to load resource')) errors.push(m.text()); });
  const step = async (what, fn) => {
    try { await fn(); ok(what); } catch (e) {
      await page.screenshot({ path: path.join(shots, 'failure.png'), fullPage: true }).catch(() => {});
      throw new Error(what + ': ' + e.message);
    }
  };
  try {
    await step('login page shown', async () => {
      await page.goto(URL);
      await page.waitForSelector('#login:not([hidden]) #token', { timeout: 10000 });
    });
    await step('wrong token refused', async () => {
      await page.fill('#token', 'not-the-token-at-all');
      await page.click('#login-button');
      await page.waitForFunction(() => document.getElementById('login-error').textContent.includes('wrong token'), null, { timeout: 5000 });
      await page.screenshot({ path: path.join(shots, 'console_login.png') });
    });
    await step('logged in, WebSocket live', async () => {
      await page.fill('#token', process.env.TOKEN);
      await page.click('#login-button');
      await page.waitForSelector('#console:not([hidden])', { timeout: 5000 });
      await page.waitForFunction(() => document.getElementById('link').textContent === 'live', null, { timeout: 10000 });
    });
    await step('four camera tiles, every camera answering (READY)', async () => {
      await page.waitForFunction(() => document.querySelectorAll('.cam').length === 4 &&
        document.querySelectorAll('.cam.live').length === 4, null, { timeout: 30000 });
      // The format each node's Hello announced (node config: gray 160x120 at 25 fps), via the daemon's status.
      await page.waitForFunction(() => [...document.querySelectorAll('.cam .format')].filter((f) =>
        f.textContent === '160×120 gray 25 fps').length === 4, null, { timeout: 10000 })
        .catch(async (e) => { throw new Error(e.message + ' ' + JSON.stringify(await page.$$eval('.cam .format', (f) => f.map((x) => x.textContent)))); });
    });
    await step('Start enabled once every expected camera is live', async () => {
      const why = async () => ' (alerts: ' + JSON.stringify(await page.$$eval('#alerts .alert', (a) => a.map((x) => x.textContent))) +
        ', blockers: ' + JSON.stringify(await page.$$eval('#blockers li', (a) => a.map((x) => x.textContent))) + ')';
      await page.waitForFunction(() => !document.getElementById('start').disabled && document.getElementById('stop').disabled, null, { timeout: 15000 })
        .catch(async (e) => { throw new Error(e.message + await why()); });
      await page.waitForFunction(() => document.getElementById('alerts').children.length === 0, null, { timeout: 15000 })
        .catch(async (e) => { throw new Error(e.message + await why()); });
      await page.screenshot({ path: path.join(shots, 'console_live.png'), fullPage: true });
    });
    await step('take started from the page: recording, running timer, live refreshing thumbnails', async () => {
      await page.fill('#take-name', 'crawl1');
      await page.click('#start');
      await page.waitForFunction(() => document.getElementById('take-state').textContent === 'recording', null, { timeout: 10000 });
      await page.waitForFunction(() => document.getElementById('take-current').textContent === '001 crawl1', null, { timeout: 5000 });
      await page.waitForFunction(() => document.getElementById('timer').textContent >= '00:02.0', null, { timeout: 10000 });
      const t0 = await page.textContent('#t0');
      if (!/^session \d+\.\d{3} s$/.test(t0)) throw new Error('T0 shown as ' + t0);
      if (!(await page.isDisabled('#start'))) throw new Error('Start enabled while recording');
      // The nodes stream while a take is armed: now every tile shows a live thumbnail.
      await page.waitForFunction(() => {
        const imgs = [...document.querySelectorAll('.cam img')];
        return imgs.length === 4 && imgs.every((i) => i.complete && i.naturalWidth > 0) &&
               document.querySelectorAll('.cam.streaming').length === 4;
      }, null, { timeout: 15000 });
      const sizes = await page.$$eval('.cam img', (imgs) => imgs.map((i) => i.naturalWidth + 'x' + i.naturalHeight));
      console.log('   thumbnails ' + sizes.join(' '));
      // Each tile names its thumbnail's own size (the picture it loaded), apart from the camera format.
      await page.waitForFunction(() => [...document.querySelectorAll('.cam')].every((t) => {
        const i = t.querySelector('img'), l = t.querySelector('.thumb');
        return i && l && i.naturalWidth > 0 && l.textContent.startsWith('thumbnail ' + i.naturalWidth + '×' + i.naturalHeight + ',');
      }), null, { timeout: 5000 });
      const before = await page.$eval('.cam img', (i) => i.src);
      await page.waitForFunction((b) => document.querySelector('.cam img').src !== b, before, { timeout: 5000 });
      {
        // The nodes' own per-camera counts (StatusReport.cameras) reach the tiles, live.
        await page.waitForFunction(() => [...document.querySelectorAll('.cam')].every((t) => {
          const fps = t.querySelector('.fps'), w = t.querySelector('.written');
          // Any measured rate > 0 proves the figure arrives; how near 25 it is depends on the machine's load.
          return fps && parseFloat(fps.textContent) > 0 && w && Number(w.textContent.replace('written ', '')) > 0;
        }), null, { timeout: 10000 });
        const tiles = await page.$$eval('.cam', (t) => t.map((x) => x.dataset.camera + ' ' + x.querySelector('.fps').textContent + ' ' +
          x.querySelector('.written').textContent + ' ' + x.querySelector('.queue').textContent + ' ' + x.querySelector('.drops').textContent));
        console.log('   tiles ' + tiles.join('; '));
      }
      await page.screenshot({ path: path.join(shots, 'console_recording.png'), fullPage: true });
    });
    await step('take stopped, in the take log with duration and a note', async () => {
      await page.waitForTimeout(1500);
      await page.click('#stop');
      await page.waitForFunction(() => document.getElementById('take-state').textContent === 'idle', null, { timeout: 20000 });
      await page.waitForFunction(() => {
        const row = document.querySelector('#take-log tr[data-take="001"]');
        return row && row.children[2].textContent === 'stopped' && /^00:0[3-9]\.\d$/.test(row.children[3].textContent);
      }, null, { timeout: 10000 });
      await page.fill('#take-log tr[data-take="001"] input', 'clean stroke, swimmer centred');
      await page.click('#take-log tr[data-take="001"] button');
      await page.waitForFunction(() => document.querySelector('#take-log tr[data-take="001"] li') &&
        document.querySelector('#take-log tr[data-take="001"] li').textContent === 'clean stroke, swimmer centred', null, { timeout: 5000 });
      {
        // Frames written per camera in the take log, once the nodes' last reports are in.
        await page.waitForFunction(() => {
          const cams = [...document.querySelectorAll('#take-log tr[data-take="001"] .log-cam')];
          return cams.length === 4 && cams.every((c) => Number(c.textContent.split(' ')[1]) >= 25);
        }, null, { timeout: 10000 });
        const lines = await page.$$eval('#take-log tr[data-take="001"] td:nth-child(5) div', (d) => d.map((x) => x.textContent));
        console.log('   take log ' + lines.join('; '));
      }
      const next = await page.inputValue('#take-name');
      if (next !== 'crawl2') throw new Error('next take name is ' + next);
      await page.screenshot({ path: path.join(shots, 'console_takelog.png'), fullPage: true });
    });
    await step('a lost node raises the alert and blocks Start', async () => {
      process.kill(Number(process.env.NODE2_PID), 'SIGKILL');
      await page.waitForFunction(() => [...document.querySelectorAll('#alerts .alert')].some((a) => a.textContent.includes('n2')), null, { timeout: 15000 });
      await page.waitForFunction(() => document.getElementById('start').disabled, null, { timeout: 5000 });
      await page.waitForSelector('#blocked:not([hidden])');
      await page.screenshot({ path: path.join(shots, 'console_alert.png'), fullPage: true });
    });
    await step('tablet portrait layout keeps big targets', async () => {
      await page.setViewportSize({ width: 768, height: 1024 });
      const box = await page.locator('#stop').boundingBox();
      if (!box || box.height < 56) throw new Error('Stop button is ' + JSON.stringify(box));
      await page.screenshot({ path: path.join(shots, 'console_portrait.png') });
    });
    if (errors.length) throw new Error('page errors: ' + errors.join(' | '));
    ok('no JavaScript errors');
  } finally {
    await context.close();
    fs.rmSync(profile, { recursive: true, force: true });
  }
})().catch((e) => { console.log('FAIL: ' + e.message); process.exit(1); });
