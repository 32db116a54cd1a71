// Browser tests of `pathtracer view`, in Debian's headless Chromium driven by playwright-core.
// Run by run.sh, which starts the server and sets VIEWER_URL and SCREENSHOT_DIR.
import { chromium } from 'playwright-core';
import { mkdtempSync, mkdirSync, rmSync } from 'node:fs';
import { tmpdir } from 'node:os';
import { join } from 'node:path';
import http from 'node:http';
import assert from 'node:assert/strict';

const url = process.env.VIEWER_URL;
const shots = process.env.SCREENSHOT_DIR || 'target/viewer-screenshots';
if (!url) throw new Error('VIEWER_URL is not set (run.sh sets it)');
mkdirSync(shots, { recursive: true });

const profile = mkdtempSync(join(tmpdir(), 'pathtracer-viewer-chromium-'));
// Playwright passes --headless and --user-data-dir=<profile> itself (launchPersistentContext).
const context = await chromium.launchPersistentContext(profile, {
  executablePath: process.env.CHROMIUM || '/usr/bin/chromium',
  headless: true,
  viewport: { width: 1280, height: 800 },
  args: ['--no-sandbox', '--disable-gpu', '--disable-background-networking', '--disable-component-update',
    '--disable-sync', '--no-first-run', '--disable-quic'],
});

const results = [];
async function test(name, fn) {
  const t0 = Date.now();
  try {
    await fn();
    results.push([name, 'ok', Date.now() - t0]);
    console.log(`ok   ${name} (${Date.now() - t0} ms)`);
  } catch (e) {
    results.push([name, 'FAIL', Date.now() - t0]);
    console.log(`FAIL ${name}: ${e.stack || e}`);
  }
}

// A coarse copy of the image canvas (every 4th pixel), to compare views.
const grab = (page) => page.evaluate(() => {
  const c = document.getElementById('image');
  const d = c.getContext('2d').getImageData(0, 0, c.width, c.height).data;
  const out = [];
  for (let i = 0; i < d.length; i += 16) out.push(d[i], d[i + 1], d[i + 2]);
  return out;
});
const meanAbsDiff = (a, b) => a.reduce((s, v, i) => s + Math.abs(v - b[i]), 0) / a.length;
const generation = (page) => page.evaluate(() => (window.viewer.header ? window.viewer.header.generation : 0));
// Waits for a full-resolution frame of a restart newer than `after` with at least `spp` samples.
const fullFrame = (page, after, spp = 1, timeout = 20000) => page.waitForFunction(
  ([g, n]) => { const h = window.viewer.header; return h && h.generation > g && !h.preview && h.spp_done >= n; },
  [after, spp], { timeout });

const page = await context.newPage();
page.on('pageerror', (e) => console.log('page error:', e.message));

await test('the page loads and shows a non-black image within 5 s', async () => {
  const t0 = Date.now();
  await page.goto(url);
  await page.waitForFunction(() => {
    const c = document.getElementById('image');
    if (!window.viewer || window.viewer.frames === 0) return false;
    const d = c.getContext('2d').getImageData(0, 0, c.width, c.height).data;
    let bright = 0;
    for (let i = 0; i < d.length; i += 4) if (d[i] + d[i + 1] + d[i + 2] > 30) bright++;
    return bright > d.length / 4 / 20;
  }, null, { timeout: 5000 });
  console.log(`     first non-black frame after ${Date.now() - t0} ms`);
  await page.screenshot({ path: join(shots, '01-loaded.png') });
});

await test('a drag changes the view', async () => {
  await fullFrame(page, 0, 3);
  const before = await grab(page);
  const g = await generation(page);
  const box = await page.locator('#image').boundingBox();
  const [x, y] = [box.x + box.width / 2, box.y + box.height / 2];
  await page.mouse.move(x, y);
  await page.mouse.down();
  for (let i = 1; i <= 10; i++) await page.mouse.move(x + 12 * i, y + 3 * i);
  await page.mouse.up();
  await fullFrame(page, g, 1);
  const after = await grab(page);
  const lat = await page.evaluate(() => window.viewer.moveLatencies);
  console.log(`     camera move → first frame of the new view: ${lat.map((v) => v.toFixed(0)).join(', ')} ms`);
  const diff = meanAbsDiff(before, after);
  assert.ok(diff > 2, `the image barely changed (mean difference ${diff.toFixed(2)} of 255)`);
  await page.screenshot({ path: join(shots, '02-dragged.png') });
});

await test('a camera move answers with a preview quickly', async () => {
  const box = await page.locator('#image').boundingBox();
  await page.mouse.move(box.x + box.width / 2, box.y + box.height / 2);
  const lat = [];
  for (let i = 0; i < 7; i++) {
    const g = await generation(page);
    await fullFrame(page, g - 1, 2); // a full-resolution pass under way, as when a user moves
    const n = await page.evaluate(() => window.viewer.moveLatencies.length);
    await page.mouse.wheel(0, i % 2 ? 100 : -100);
    await page.waitForFunction((k) => window.viewer.moveLatencies.length > k, n, { timeout: 5000 });
    lat.push(await page.evaluate(() => window.viewer.moveLatencies.at(-1)));
  }
  lat.sort((a, b) => a - b);
  const median = lat[lat.length >> 1];
  console.log(`     wheel step → first frame of the new view: median ${median.toFixed(0)} ms (${lat.map((v) => v.toFixed(0)).join(', ')})`);
  assert.ok(median < Number(process.env.MAX_MOVE_MS || 2000), `median ${median} ms`);
});

await test('switching to the normals integrator changes the image', async () => {
  await page.keyboard.press('Space'); // reset the camera
  await page.waitForTimeout(200);
  const g0 = await generation(page);
  await fullFrame(page, g0 - 1, 1);
  const before = await grab(page);
  const g = await generation(page);
  await page.selectOption('select[name=integrator]', 'normals');
  await fullFrame(page, g, 1);
  const after = await grab(page);
  const diff = meanAbsDiff(before, after);
  assert.ok(diff > 10, `normals look like the render (mean difference ${diff.toFixed(2)})`);
  // Normals are colourful: some pixel has a clearly non-grey colour.
  assert.ok(after.some((v, i) => i % 3 === 0 && Math.abs(v - after[i + 1]) > 40), 'no colour in the normals');
  await page.screenshot({ path: join(shots, '03-normals.png') });
  await page.selectOption('select[name=integrator]', 'path');
});

await test('the BVH view draws boxes and the arrow keys walk the levels', async () => {
  await page.locator('#stage').focus();
  await page.keyboard.press('v');
  await page.waitForFunction(() => window.viewer.bvhSegments > 0, null, { timeout: 5000 });
  const level = async () => (await page.locator('#bvh-depth').textContent()).trim();
  const l1 = await level();
  const n1 = await page.evaluate(() => window.viewer.bvhSegments);
  // "depth / deepest": walk down when there is a deeper level, else up (a small scene's
  // 8-wide tree may be a root and its leaves only).
  const [d1, deepest] = l1.split('/').map((v) => parseInt(v, 10));
  const down = d1 < deepest;
  await page.keyboard.press(down ? 'ArrowDown' : 'ArrowUp');
  await page.waitForFunction((l) => document.getElementById('bvh-depth').textContent.trim() !== l, l1);
  await page.waitForFunction(() => window.viewer.bvhSegments > 0);
  const n2 = await page.evaluate(() => window.viewer.bvhSegments);
  const [shallow, deep] = down ? [n1, n2] : [n2, n1];
  assert.ok(deep >= shallow, `a deeper level has fewer edges (${deep} < ${shallow})`);
  const drawn = await page.evaluate(() => {
    const c = document.getElementById('overlay');
    const d = c.getContext('2d').getImageData(0, 0, c.width, c.height).data;
    let n = 0;
    for (let i = 3; i < d.length; i += 4) if (d[i] > 0) n++;
    return n;
  });
  assert.ok(drawn > 100, `only ${drawn} overlay pixels drawn`);
  console.log(`     levels ${l1} → ${await level()}, ${n1} → ${n2} edges, ${await page.locator('#bvh-info').textContent()}`);
  await fullFrame(page, (await generation(page)) - 1, 4, 60000);
  await page.screenshot({ path: join(shots, 'viewer_bvh.png') });
  await page.keyboard.press(down ? 'ArrowUp' : 'ArrowDown');
  await page.keyboard.press('v');
  // Off means off, even with the answer to ArrowUp still on its way.
  await page.waitForTimeout(500);
  const left = await page.evaluate(() => {
    const c = document.getElementById('overlay');
    const d = c.getContext('2d').getImageData(0, 0, c.width, c.height).data;
    let n = 0;
    for (let i = 3; i < d.length; i += 4) if (d[i] > 0) n++;
    return n;
  });
  assert.equal(left, 0, 'boxes still drawn after V turned them off');
});

await test('traversal requests are refused', async () => {
  const statuses = await page.evaluate(async () => {
    const out = [];
    // (Chromium resolves `/../` and `/%2e%2e/` itself before sending; these it sends as they are.)
    for (const p of ['/..%2f..%2fCargo.toml', '/app.js%2f..%2f..%2fCargo.toml', '/api/pixel?x=0&y=..%2f..%2f']) {
      out.push((await fetch(p)).status);
    }
    return out;
  });
  assert.deepEqual(statuses, [400, 400, 400]);
  // Raw `/../` and `%2e%2e` as a client other than a browser sends them (node's http does not
  // normalise paths).
  for (const path of ['/../../etc/passwd', '/%2e%2e/%2e%2e/etc/passwd', '/%2E%2E%5cCargo.toml']) {
    const raw = await new Promise((resolve, reject) => {
      http.get(new URL(url), { path }, (r) => { r.resume(); resolve(r.statusCode); }).on('error', reject);
    });
    assert.equal(raw, 400, path);
  }
  const page404 = await page.evaluate(async () => (await fetch('/etc/passwd')).status);
  assert.equal(page404, 404);
});

await test('a second tab works and is told that the view is shared', async () => {
  const second = await context.newPage();
  await second.goto(url);
  await second.waitForFunction(() => window.viewer && window.viewer.frames > 0, null, { timeout: 5000 });
  const g = await generation(page);
  await second.keyboard.press('Space');
  await page.waitForFunction((g0) => window.viewer.header.generation > g0, g, { timeout: 5000 });
  await page.waitForFunction(() => document.getElementById('clients').textContent.includes('2 tabs'), null, { timeout: 5000 });
  await second.close();
});

await test('the pixel inspector reports samples, mean and standard error', async () => {
  const g = await generation(page);
  await fullFrame(page, g - 1, 3);
  const box = await page.locator('#image').boundingBox();
  await page.mouse.click(box.x + box.width * 0.3, box.y + box.height * 0.7);
  await page.waitForFunction(() => window.viewer.lastPixel !== null, null, { timeout: 5000 });
  const p = await page.evaluate(() => window.viewer.lastPixel);
  assert.ok(p.samples >= 3 && p.passes >= 2 && p.std_error !== null, JSON.stringify(p));
  assert.match(await page.locator('#inspector').textContent(), /samples/);
});

await test('the help overlay lists the keys', async () => {
  await page.keyboard.press('h');
  assert.ok(await page.locator('#help').isVisible());
  assert.match(await page.locator('#help').textContent(), /orbit/);
  await page.keyboard.press('Escape');
  assert.ok(!(await page.locator('#help').isVisible()));
});

await test('screenshot of the refined render', async () => {
  const target = await page.evaluate(() => window.viewer.header.spp_target);
  const g = await generation(page);
  await fullFrame(page, g - 1, Math.min(target, Number(process.env.SCREENSHOT_SPP || 64)), 120000);
  await page.screenshot({ path: join(shots, 'viewer.png') });
});

await context.close();
rmSync(profile, { recursive: true, force: true });
const failed = results.filter((r) => r[1] !== 'ok');
console.log(`${results.length - failed.length} passed, ${failed.length} failed; screenshots in ${shots}`);
process.exit(failed.length ? 1 : 0);
