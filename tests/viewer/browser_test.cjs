// The live viewer in a real browser (Debian's chromium, headless, driven by puppeteer-core): the
// first frame shows the scene, a drag orbits the camera and changes the image, and the command the
// page shows, rendered by the CLI, gives the page's PNG bytes.
// node browser_test.cjs MODULES_DIR PATHTRACER SCENE WORKDIR
"use strict";
const { spawn, spawnSync } = require("child_process");
const fs = require("fs");
const path = require("path");

const [modules, pathtracer, scene, work] = process.argv.slice(2);
const puppeteer = require(path.resolve(modules, "puppeteer-core"));
const chromium = process.env.PT_CHROMIUM || "/usr/bin/chromium";

let failed = 0, passed = 0;
function check(ok, what) {
  if (ok) ++passed;
  else { ++failed; console.error("FAILED: " + what); }
}
const sleep = (ms) => new Promise((r) => setTimeout(r, ms));

function startServer() {
  return new Promise((resolve, reject) => {
    const p = spawn(pathtracer, ["--serve", "127.0.0.1:0", "-t", "2", "-r", "160", "120", "-s", "16", "-m", "3", scene]);
    let out = "";
    p.stdout.on("data", (d) => {
      out += d;
      const m = out.match(/Serving on (http:\/\/[^\s]+)/);
      if (m) resolve({ proc: p, url: m[1], log: () => out });
    });
    p.stderr.on("data", (d) => { out += d; });
    p.on("exit", (code) => reject(new Error("server exited with " + code + ": " + out)));
    setTimeout(() => reject(new Error("no Serving line: " + out)), 20000);
  });
}

async function main() {
  fs.mkdirSync(work, { recursive: true });
  const server = await startServer();
  const base = server.url.split("/?")[0], token = new URL(server.url).searchParams.get("token");
  const state = async () => (await fetch(`${base}/api/state?token=${token}`)).json();
  const browser = await puppeteer.launch({ executablePath: chromium, headless: true,
                                           args: ["--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage"] });
  try {
    const page = await browser.newPage();
    await page.setViewport({ width: 900, height: 600 });
    await page.goto(server.url);
    // The first frame.
    await page.waitForFunction(() => document.getElementById("view").dataset.frame !== undefined, { timeout: 30000 });
    const pixels = () => page.evaluate(() => {
      const c = document.getElementById("view");
      return Array.from(c.getContext("2d").getImageData(0, 0, c.width, c.height).data);
    });
    const first = await pixels();
    const size = await page.evaluate(() => [document.getElementById("view").width, document.getElementById("view").height]);
    check(size[0] === 160 && size[1] === 120, "the canvas is the image's size: " + size);
    let lit = 0;
    for (let i = 0; i < first.length; i += 4) lit += first[i] + first[i + 1] + first[i + 2] > 30;
    check(lit > 0.3 * first.length / 4, `the canvas shows the scene (${lit} of ${first.length / 4} pixels lit)`);

    // Drag to orbit.
    const before = await state();
    const box = await (await page.$("#view")).boundingBox();
    const cx = box.x + box.width / 2, cy = box.y + box.height / 2;
    await page.mouse.move(cx, cy);
    await page.mouse.down();
    await page.mouse.move(cx + 50, cy + 10, { steps: 5 });
    await page.mouse.up();
    let after = before;
    for (let i = 0; i < 100; ++i) {
      after = await state();
      if (after.done && JSON.stringify(after.view.look_from) !== JSON.stringify(before.view.look_from)) break;
      await sleep(100);
    }
    check(JSON.stringify(after.view.look_from) !== JSON.stringify(before.view.look_from), "the drag moved the camera");
    check(after.done, "the render after the drag finished");
    // The page shows the finished frame.
    await page.waitForFunction((f) => Number(document.getElementById("view").dataset.frame) >= f, { timeout: 30000 }, after.frame);
    const second = await pixels();
    let changed = 0;
    for (let i = 0; i < second.length; ++i) changed += second[i] !== first[i];
    check(changed > 1000, `the image changed (${changed} channel values)`);

    // Pan (shift-drag) moves the target; the wheel dollies; "select cell" and a drag render a cell.
    const untilState = async (ok) => {
      let st = await state();
      for (let i = 0; i < 100 && !ok(st); ++i) { await sleep(100); st = await state(); }
      return st;
    };
    const dist = (v) => Math.hypot(...v.look_from.map((x, i) => x - v.look_at[i]));
    const orbited = await state();
    await page.keyboard.down("Shift");
    await page.mouse.move(cx, cy);
    await page.mouse.down();
    await page.mouse.move(cx + 20, cy - 15, { steps: 4 });
    await page.mouse.up();
    await page.keyboard.up("Shift");
    const panned = await untilState((st) => JSON.stringify(st.view.look_at) !== JSON.stringify(orbited.view.look_at));
    check(JSON.stringify(panned.view.look_at) !== JSON.stringify(orbited.view.look_at), "shift-drag pans the target");
    check(Math.abs(dist(panned.view) - dist(orbited.view)) < 1e-3 * dist(orbited.view), "a pan keeps the distance");
    await page.mouse.move(cx, cy);
    await page.mouse.wheel({ deltaY: 400 });
    const dollied = await untilState((st) => dist(st.view) > 1.2 * dist(panned.view));
    check(dist(dollied.view) > 1.2 * dist(panned.view), "the wheel dollies out");
    await page.click("#cellmode");
    await page.mouse.move(box.x + 20, box.y + 20);
    await page.mouse.down();
    await page.mouse.move(box.x + 100, box.y + 80, { steps: 4 });
    await page.mouse.up();
    const celled = await untilState((st) => Array.isArray(st.settings.cell) && st.done);
    check(Array.isArray(celled.settings.cell) && celled.command.includes("--cell"), "a drag in cell mode renders a cell (-p)");
    await page.select("#mode", "normals");
    const normals = await untilState((st) => st.settings.mode === "normals" && st.done);
    check(normals.command.includes("--mode normals"), "the mode control sets --mode");
    await page.click("#reset");
    const reset = await untilState((st) => !("look-from" in st.options) && st.done);
    check(!("look-from" in reset.options), "reset view drops the view's options");

    // The command reproduces the image.
    await untilState((st) => st.done);
    await page.waitForFunction((f) => Number(document.getElementById("view").dataset.frame) >= f, { timeout: 30000 }, (await state()).frame);
    const command = await page.$eval("#command", (el) => el.value);
    const final = await state();
    check(command === final.command, "the command field shows the state's command");
    const png = Buffer.from(await (await fetch(`${base}/api/image.png?token=${token}`)).arrayBuffer());
    const out = path.join(work, "cli.png");
    const r = spawnSync("bash", ["-c", `${pathtracer} --quiet ${command} -f ${out}`], { encoding: "utf8" });
    check(r.status === 0, "the CLI renders the command: " + r.stderr);
    check(fs.existsSync(out) && Buffer.compare(fs.readFileSync(out), png) === 0, "the CLI's PNG has the page's bytes");
    console.log(`command: ${command}; cancel: ${final.cancel_ms.toFixed(1)} ms after the last change`);
  } finally {
    await browser.close();
    server.proc.kill("SIGINT");
    const code = await new Promise((r) => server.proc.on("exit", (c, sig) => r(c === null ? sig : c)));
    check(code === 130, "SIGINT stops the server with status 130, got " + code);
  }
  console.log(`${passed} passed, ${failed} failed`);
  process.exit(failed ? 1 : 0);
}

main().catch((e) => { console.error(e); process.exit(1); });
