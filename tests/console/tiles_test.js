// The camera tiles in headless Chromium against console_fake_session (tests/console/tiles_test.sh).
// Env: URL, TOKEN, SHOTS, CHROMIUM, PLAYWRIGHT_CORE. Prints "ok: ..." lines; exits non-zero on
// the first failed expectation.
'use strict';
const fs = require('fs');
const os = require('os');
const path = require('path');
const { chromium } = require(process.env.PLAYWRIGHT_CORE);

const shots = process.env.SHOTS;
const started = Date.now();  // each ok line says when (s since start): where a slow run spent its time
const ok = (what) => console.log('ok: ' + what + ' [' + ((Date.now() - started) / 1000).toFixed(1) + ' s]');
const tile = (id) => `.cam[data-camera="${id}"]`;

(async () => {
  const profile = fs.mkdtempSync(path.join(os.tmpdir(), 'swimcap-chromium-'));
  const context = await chromium.launchPersistentContext(profile, {
    executablePath: process.env.CHROMIUM,
    headless: true,
    viewport: { width: 1180, height: 820 },
    args: ['--headless', '--no-sandbox', '--disable-gpu', '--disable-quic', '--no-first-run',
           '--disable-background-networking', '--disable-component-update', '--disable-sync'],
  });
  const page = context.pages()[0] || await context.newPage();
  const errors = [];
  page.on('pageerror', (e) => errors.push(String(e)));
  page.on('console', (m) => { if (m.type() === 'error' && !m.text().startsWith('Failed to load resource')) errors.push(m.text()); });
  const step = async (what, fn) => {
    try { await fn(); ok(what); } catch (e) {
      await page.screenshot({ path: path.join(shots, 'failure.png'), fullPage: true }).catch(() => {});
      throw new Error(what + ': ' + e.message);
    }
  };
  const text = (sel) => page.$eval(sel, (e) => e.textContent);
  try {
    await step('logged in, three tiles', async () => {
      await page.goto(process.env.URL);
      await page.waitForSelector('#login:not([hidden]) #token', { timeout: 10000 });
      await page.fill('#token', process.env.TOKEN);
      await page.click('#login-button');
      await page.waitForSelector('#console:not([hidden])', { timeout: 5000 });
      await page.waitForFunction(() => document.querySelectorAll('.cam.live').length === 3, null, { timeout: 15000 });
    });
    await step('idle: earlier drops amber with count and reason, clean camera says so, no drops alert', async () => {
      await page.waitForSelector(tile('n2/cam0') + '.drops-past', { timeout: 5000 });
      const t = await text(tile('n2/cam0') + ' .drops');
      if (t !== 'drops 4 (4 queue overflow)') throw new Error('n2/cam0 drops line: ' + t);
      if ((await text(tile('n1/cam0') + ' .drops')) !== 'no drops') throw new Error('n1/cam0 is not clean');
      const cls = await page.$eval(tile('n1/cam0'), (e) => e.className);
      if (/drops-/.test(cls)) throw new Error('n1/cam0 tile class ' + cls);
      const alerts = await page.$$eval('#alerts .alert', (a) => a.map((x) => x.textContent));
      if (alerts.some((a) => a.includes('dropping'))) throw new Error('drops alert while idle: ' + alerts);
    });
    const formats = { 'n1/cam0': '1920×1080 gray 25 fps', 'n1/cam1': '720×576 dv 25 fps bottom-first',
      'n2/cam0': '1280×720 uyvy422 29.97 fps' };
    const checkFormats = async () => {
      for (const [cam, want] of Object.entries(formats)) {
        const got = await text(tile(cam) + ' .format');
        if (got !== want) throw new Error(cam + ' format line "' + got + '", want "' + want + '"');
      }
    };
    await step('idle: each tile shows its camera\'s configured resolution, pixel format and fps; no thumbnail yet', async () => {
      await checkFormats();
      const thumbs = await page.$$eval('.cam .thumb', (t) => t.length);
      if (thumbs !== 0) throw new Error(thumbs + ' thumbnail lines before any thumbnail');
    });
    await step('recording: fps, frames captured/written growing, queue depth shown', async () => {
      await page.fill('#take-name', 'crawl1');
      await page.click('#start');
      await page.waitForFunction(() => document.getElementById('take-state').textContent === 'recording', null, { timeout: 10000 });
      await page.waitForFunction((sel) => document.querySelector(sel + ' .fps').textContent === '25.0 fps now', tile('n1/cam0'), { timeout: 5000 });
      const written = async () => Number((await text(tile('n1/cam0') + ' .written')).replace('written ', ''));
      const w0 = await written();
      await page.waitForFunction((args) => Number(document.querySelector(args.sel + ' .written').textContent.replace('written ', '')) >= args.min,
        { sel: tile('n1/cam0'), min: w0 + 20 }, { timeout: 5000 });
      const q = await text(tile('n1/cam1') + ' .queue');
      if (!/^queue 2\d\/64$/.test(q)) throw new Error('n1/cam1 queue shown as ' + q);
      const cap = await text(tile('n1/cam1') + ' .captured');
      if (!/^captured \d+$/.test(cap)) throw new Error('captured shown as ' + cap);
    });
    await step('dropping camera: red tile, count and reasons, alert naming it; others unchanged', async () => {
      await page.waitForSelector(tile('n1/cam1') + '.drops-rising', { timeout: 5000 });
      await page.waitForFunction((sel) => /^DROPPING: \d+ \(\d+ device gap, \d+ queue overflow\)$/.test(
        document.querySelector(sel + ' .drops').textContent), tile('n1/cam1'), { timeout: 5000 });
      await page.waitForFunction(() => [...document.querySelectorAll('#alerts .alert.error')].some((a) =>
        /^camera n1\/cam1 is dropping frames: \d+ so far \(\d+ device gap/.test(a.textContent)), null, { timeout: 5000 });
      const bg = await page.$eval(tile('n1/cam1') + ' .drops', (e) => getComputedStyle(e).backgroundColor);
      if (bg !== 'rgb(176, 0, 0)') throw new Error('drops line background ' + bg);
      const amber = await page.$eval(tile('n2/cam0'), (e) => getComputedStyle(e).borderTopColor);
      if (amber !== 'rgb(255, 176, 0)') throw new Error('amber tile border ' + amber);
      if ((await text(tile('n1/cam0') + ' .drops')) !== 'no drops') throw new Error('n1/cam0 shows drops');
      await page.waitForFunction(() => [...document.querySelectorAll('.cam img')].every((i) => i.complete && i.naturalWidth === 320), null, { timeout: 10000 });
      await page.screenshot({ path: path.join(shots, 'console_drops.png'), fullPage: true });
    });
    await step('thumbnails: their own 320x240 size shown apart from the camera format', async () => {
      await page.waitForFunction(() => document.querySelectorAll('.cam .thumb').length === 3, null, { timeout: 5000 });
      const lines = await page.$$eval('.cam .thumb', (t) => t.map((x) => x.textContent));
      if (!lines.every((l) => /^thumbnail 320×240, \d+\.\d s old$/.test(l))) throw new Error('thumbnail lines ' + JSON.stringify(lines));
      await checkFormats();
      const api = await page.evaluate(async () => (await (await fetch('/api/state')).json()).nodes);
      const f = api[0].cameras[1].format;
      if (f.width !== 720 || f.height !== 576 || f.pixel_format !== 'dv' || f.rate_num !== 25 || f.rate_den !== 1 ||
          f.field_order !== 'bottom-first' || api[0].cameras[1].thumb_width !== 320) {
        throw new Error('API n1/cam1 ' + JSON.stringify(api[0].cameras[1]));
      }
    });
    await step('take log: frames per node (acked) and per camera, drops with reasons', async () => {
      await page.waitForTimeout(1000);
      await page.click('#stop');
      await page.waitForFunction(() => document.getElementById('take-state').textContent === 'idle', null, { timeout: 10000 });
      await page.waitForSelector('#take-log tr[data-take="001"] .log-cam[data-camera="n1/cam1"]', { timeout: 5000 });
      const row = '#take-log tr[data-take="001"]';
      const n1 = await page.$$eval(row + ' .log-node', (d) => d.map((x) => x.textContent));
      if (n1.length !== 2 || !/^n1: \d+ frames, \d+ drops$/.test(n1[0]) || !/^n2: \d+ frames, 0 drops$/.test(n1[1])) {
        throw new Error('node lines ' + JSON.stringify(n1));
      }
      const cam1 = await text(row + ' .log-cam[data-camera="n1/cam1"]');
      if (!/^cam1 \d+ \/ \d+ drops \(\d+ device gap, \d+ queue overflow\)$/.test(cam1)) throw new Error('n1/cam1 line ' + cam1);
      const cam0 = await text(row + ' .log-cam[data-camera="n1/cam0"]');
      const frames = Number(cam0.replace('cam0 ', ''));
      if (!(frames >= 40)) throw new Error('n1/cam0 line ' + cam0);
      // The page agrees with the API it renders.
      const api = await page.evaluate(async () => (await (await fetch('/api/takes')).json()).takes[0]);
      if (api.cameras['n1/cam0'].frames !== frames) throw new Error('API says ' + api.cameras['n1/cam0'].frames);
      if (!api.nodes.n1.frames_acked || api.nodes.n1.frames !== api.frames_written.n1) throw new Error('n1 frames not the acked figure');
      console.log('   take 001: ' + n1.join('; ') + '; ' + cam1);
    });
    if (errors.length) throw new Error('page errors: ' + errors.join(' | '));
    ok('no JavaScript errors');
  } finally {
    await context.close();
    fs.rmSync(profile, { recursive: true, force: true });
  }
})().catch((e) => { console.log('FAIL: ' + e.message); process.exit(1); });
