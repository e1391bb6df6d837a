// Loads a facecap .glb in three.js in headless Chromium, plays its take and takes
// screenshots: node check.mjs GLB OUT_DIR CHROMIUM [SECONDS,...]
// Needs `npm install three puppeteer-core` in this folder (no browser download: Chromium
// is the system's). Prints what three.js loaded as JSON.
import http from 'node:http';
import fs from 'node:fs';
import path from 'node:path';
import puppeteer from 'puppeteer-core';
const [glb, out, chromium, times = '0,1,2,3'] = process.argv.slice(2);
const here = path.dirname(new URL(import.meta.url).pathname);
const types = { '.html': 'text/html', '.js': 'text/javascript', '.glb': 'model/gltf-binary' };
const server = http.createServer((req, res) => {
  const url = new URL(req.url, 'http://x');
  const file = url.pathname === '/take.glb' ? path.resolve(glb) : path.join(here, url.pathname);
  fs.readFile(file, (err, data) => {
    if (err) { res.writeHead(404); res.end(); return; }
    res.writeHead(200, { 'Content-Type': types[path.extname(file)] || 'application/octet-stream' });
    res.end(data);
  });
}).listen(0, '127.0.0.1');
await new Promise((r) => server.once('listening', r));
const port = server.address().port;
const browser = await puppeteer.launch({
  executablePath: chromium,
  headless: true,
  args: ['--no-sandbox', '--use-angle=swiftshader', '--enable-unsafe-swiftshader', '--ignore-gpu-blocklist'],
});
try {
  const page = await browser.newPage();
  page.on('console', (m) => console.error('page:', m.text()));
  await page.setViewport({ width: 480, height: 540 });
  await page.goto(`http://127.0.0.1:${port}/page.html?glb=take.glb`);
  await page.waitForFunction('window.report !== undefined', { timeout: 60000 });
  const report = await page.evaluate('window.report');
  if (report.error) throw new Error(report.error);
  if (report.targets === 0 || report.animations === 0) {
    throw new Error(`three.js found ${report.targets} morph targets and ${report.animations} animations`);
  }
  fs.mkdirSync(out, { recursive: true });
  const shots = [];
  for (const t of times.split(',').map(Number)) {
    await page.evaluate(`window.renderAt(${t})`);
    const file = path.join(out, `three_${t.toFixed(2)}.png`);
    await page.screenshot({ path: file });
    shots.push(file);
  }
  console.log(JSON.stringify({ ...report, targetNames: report.targetNames.slice(0, 3), shots }));
} finally {
  await browser.close();
  server.close();
}
