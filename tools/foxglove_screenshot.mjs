// Screenshot of a snakeform log in the open-source Foxglove Studio, with the shipped layout.
//
//   node tools/foxglove_screenshot.mjs --deps DIR --log RUN.mcap --at 70 --out shot.png
//       [--layout docs/foxglove/snakeform-layout.json] [--width 1600] [--height 1000]
//       [--play 0] [--settle 25] [--chromium /usr/bin/chromium] [--force]
//
// Not part of `make test` or CI. DIR holds a node_modules with the npm packages
// @foxglove/studio-base@1.48.0 (the app, shipped prebuilt as a UMD bundle in its assets/),
// react@17.0.2, react-dom@17.0.2 and playwright-core; the browser is Debian's chromium. The
// script serves the bundle, the log and a small page on 127.0.0.1, opens the log as a "remote
// file" (HTTP range requests, as the app reads it), selects the layout, seeks to --at minus --play
// seconds after the log's start, waits --settle seconds for the panels to load (the plots preload
// the whole log), plays until the app's clock reads --at (so the events panel lists what happened
// in the last --play seconds), pauses, and writes the PNG. It prints each distinct problem the app
// reports.
// docs/logs.md ("Foxglove layout") shows it in use.

import fs from "node:fs";
import http from "node:http";
import path from "node:path";
import { createRequire } from "node:module";
import { parseArgs } from "node:util";

const { values: opt } = parseArgs({
  options: {
    deps: { type: "string" },
    log: { type: "string" },
    layout: { type: "string", default: "docs/foxglove/snakeform-layout.json" },
    at: { type: "string", default: "0" },
    out: { type: "string" },
    width: { type: "string", default: "1600" },
    height: { type: "string", default: "1000" },
    settle: { type: "string", default: "25" },
    play: { type: "string", default: "0" },
    chromium: { type: "string", default: "/usr/bin/chromium" },
    force: { type: "boolean", default: false },
  },
});

function fail(msg) {
  console.error(`foxglove_screenshot: ${msg}`);
  process.exit(2);
}
for (const key of ["deps", "log", "out"]) {
  if (!opt[key]) fail(`--${key} is required`);
}
if (fs.existsSync(opt.out) && !opt.force) fail(`${opt.out}: exists (use --force)`);
for (const key of ["log", "layout"]) {
  if (!fs.existsSync(opt[key])) fail(`--${key} ${opt[key]}: no such file`);
}

const require = createRequire(path.resolve(opt.deps, "package.json"));
const pkgDir = (name) => path.dirname(require.resolve(`${name}/package.json`));
const studioAssets = path.join(pkgDir("@foxglove/studio-base"), "assets");
const { chromium } = require("playwright-core");

// The log starts at its first message's time; we seek relative to it via the deep link's `time`.
function logStartNs(file) {
  // MCAP Statistics record (opcode 0x0b): message_count u64, schema_count u16,
  // channel_count u32, attachment_count u32, metadata_count u32, chunk_count u32, start u64.
  const buf = fs.readFileSync(file);
  const summaryStart = buf.readBigUInt64LE(buf.length - 8 - 4 - 8 - 8);
  for (let at = Number(summaryStart); at < buf.length - 8; ) {
    const op = buf[at];
    const len = Number(buf.readBigUInt64LE(at + 1));
    if (op === 0x0b) return buf.readBigUInt64LE(at + 9 + 8 + 2 + 4 + 4 + 4 + 4);
    at += 9 + len;
  }
  fail(`${file}: no statistics record in its summary`);
}

const page = `<!doctype html>
<html><head><meta charset="utf-8"><title>snakeform in Foxglove Studio</title>
<style>html,body,#root{margin:0;height:100%;width:100%}</style></head>
<body><div id="root"></div>
<script src="/react/umd/react.production.min.js"></script>
<script src="/react-dom/umd/react-dom.production.min.js"></script>
<script>window["react"] = React; window["react-dom"] = ReactDOM;</script>
<script src="/studio/index.js"></script>
<script src="/main.js"></script>
</body></html>`;

// The app's web shell (what studio-web adds around studio-base's App): in-memory settings and
// layout storage seeded with our layout, and the data sources the desktop app offers for files.
const main = `
(async () => {
  const layout = await (await fetch("/layout.json")).json();
  const seed = {
    id: "snakeform", name: "snakeform", permission: "CREATOR_WRITE",
    baseline: { data: layout, savedAt: new Date().toISOString() },
    working: undefined, syncInfo: undefined,
  };
  const spaces = new Map();
  const space = (ns) => {
    if (!spaces.has(ns)) spaces.set(ns, new Map([[seed.id, seed]]));
    return spaces.get(ns);
  };
  const layoutStorage = {
    list: async (ns) => [...space(ns).values()],
    get: async (ns, id) => space(ns).get(id),
    put: async (ns, l) => { space(ns).set(l.id, l); return l; },
    delete: async (ns, id) => { space(ns).delete(id); },
    importLayouts: async () => {},
  };
  const settings = new Map();
  const appConfiguration = {
    get: (k) => settings.get(k),
    set: async (k, v) => { settings.set(k, v); },
    addChangeListener: () => {},
    removeChangeListener: () => {},
  };
  localStorage.setItem("studio.profile-data", JSON.stringify({
    currentLayoutId: seed.id,
    onboarding: { settingsTooltipShownForPanelTypes: ["3D"] },
  }));
  // Start with the left sidebar (data source, topics) closed: the panels get the whole window.
  localStorage.setItem("fox.workspace", JSON.stringify({ state: { sidebarItem: null }, version: 0 }));
  overwriteFetch();
  await waitForFonts();
  await initI18n();
  const dataSources = [new McapLocalDataSourceFactory(), new RemoteDataSourceFactory()];
  ReactDOM.render(
    React.createElement(App, {
      deepLinks: [window.location.href],
      dataSources, appConfiguration, layoutStorage,
      extensionLoaders: [], enableGlobalCss: true,
    }),
    document.getElementById("root"),
  );
})().catch((e) => console.error("snakeform shell:", e));
`;

function serveFile(req, res, file, type) {
  const size = fs.statSync(file).size;
  const range = /^bytes=(\d*)-(\d*)$/.exec(req.headers.range ?? "");
  const headers = { "Content-Type": type, "Accept-Ranges": "bytes", "Cache-Control": "no-store" };
  if (!range) {
    res.writeHead(200, { ...headers, "Content-Length": size });
    fs.createReadStream(file).pipe(res);
    return;
  }
  const start = range[1] ? Number(range[1]) : size - Number(range[2]);
  const end = range[1] && range[2] ? Math.min(Number(range[2]), size - 1) : size - 1;
  res.writeHead(206, {
    ...headers,
    "Content-Range": `bytes ${start}-${end}/${size}`,
    "Content-Length": end - start + 1,
  });
  fs.createReadStream(file, { start, end }).pipe(res);
}

const types = { ".js": "text/javascript", ".wasm": "application/wasm", ".png": "image/png",
  ".svg": "image/svg+xml", ".woff2": "font/woff2", ".ttf": "font/ttf", ".json": "application/json" };
const server = http.createServer((req, res) => {
  const url = new URL(req.url, "http://x");
  const p = decodeURIComponent(url.pathname);
  const cors = { "Access-Control-Allow-Origin": "*" };
  if (p === "/favicon.ico") {
    res.writeHead(204).end();
  } else if (p === "/") {
    res.writeHead(200, { "Content-Type": "text/html", ...cors }).end(page);
  } else if (p === "/main.js") {
    res.writeHead(200, { "Content-Type": "text/javascript" }).end(main);
  } else if (p === "/layout.json") {
    serveFile(req, res, opt.layout, "application/json");
  } else if (p === "/log.mcap") {
    serveFile(req, res, opt.log, "application/octet-stream");
  } else {
    const [, root, rest] = /^\/(studio|react|react-dom)\/(.*)$/.exec(p) ?? [];
    const dir = root === "studio" ? studioAssets : root ? pkgDir(root) : undefined;
    const file = dir && path.join(dir, path.normalize(rest));
    if (!file || !file.startsWith(dir) || !fs.existsSync(file)) {
      res.writeHead(404).end();
      return;
    }
    serveFile(req, res, file, types[path.extname(file)] ?? "application/octet-stream");
  }
});
await new Promise((ok) => server.listen(0, "127.0.0.1", ok));
const base = `http://127.0.0.1:${server.address().port}`;

const startNs = logStartNs(opt.log);
const atNs = startNs + BigInt(Math.round((Number(opt.at) - Number(opt.play)) * 1e9));
const stamp = new Date(Number(atNs / 1000000n)).toISOString().replace(/\.(\d{3})Z$/, (_, ms) =>
  `.${ms}${String(atNs % 1000000n).padStart(6, "0")}Z`);
const link = new URL(base + "/");
link.searchParams.set("ds", "remote-file");
link.searchParams.set("ds.url", `${base}/log.mcap`);
link.searchParams.set("layoutId", "snakeform");
link.searchParams.set("time", stamp);

const browser = await chromium.launch({
  executablePath: opt.chromium,
  args: ["--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
    "--disable-background-networking", "--disable-component-update", "--disable-sync",
    "--use-gl=angle", "--use-angle=swiftshader", "--enable-unsafe-swiftshader"],
});
try {
  const context = await browser.newContext({
    viewport: { width: Number(opt.width), height: Number(opt.height) },
    colorScheme: "light",
    timezoneId: "UTC",
  });
  const tab = await context.newPage();
  const seen = new Set();
  const report = (text) => {
    const line = text.split("\n")[0];
    if (!seen.has(line)) console.error(`[page] ${line}`);
    seen.add(line);
  };
  tab.on("console", (m) => {
    if (m.type() === "error") report(m.text().replace(/channel \d+/g, "channel N"));
  });
  tab.on("pageerror", (e) => report(e.message));
  tab.on("response", (r) => {
    if (r.status() >= 400) report(`HTTP ${r.status()} for ${r.url()}`);
  });
  console.log(`opening ${link} (seeks to ${stamp})`);
  await tab.goto(link.toString(), { waitUntil: "load" });
  await tab.waitForTimeout(Number(opt.settle) * 1000);
  if (Number(opt.play) > 0) {
    // The playback bar shows the log's time of day in a text field.
    const day = 86400;
    const startTod = Number(startNs % BigInt(day * 1e9)) / 1e9;
    const elapsed = async () => {
      const text = await tab.evaluate(() => {
        const clock = /^\d{1,2}:\d\d:\d\d\.\d{3} (AM|PM)/;
        return [...document.querySelectorAll("input")].map((e) => e.value).find((v) => clock.test(v));
      });
      const [, h, m, sec, half] = /^(\d+):(\d+):([\d.]+) (AM|PM)/.exec(text) ?? [];
      if (h === undefined) fail("the playback clock is not on the page");
      const tod = (Number(h) % 12 + (half === "PM" ? 12 : 0)) * 3600 + Number(m) * 60 + Number(sec);
      return (tod - startTod + day) % day;
    };
    console.log(`clock at ${(await elapsed()).toFixed(3)} s`);
    await tab.keyboard.press("Space");
    const deadline = Date.now() + 120000;
    while ((await elapsed()) < Number(opt.at) && Date.now() < deadline) {
      await tab.waitForTimeout(50);
    }
    await tab.keyboard.press("Space");
    await tab.waitForTimeout(5000);
    console.log(`paused at ${(await elapsed()).toFixed(3)} s`);
  }
  await tab.screenshot({ path: opt.out });
  console.log(`wrote ${opt.out}`);
} finally {
  await browser.close();
  server.close();
}
