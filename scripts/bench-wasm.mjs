// Times the fit as WebAssembly under node (the same pipeline::bench_fit as natively) and prints
// the numbers. Usage: node scripts/bench-wasm.mjs DIR, where DIR holds a wasm-pack --target web
// build named magcomp.
import { readFileSync } from "node:fs";
import { resolve } from "node:path";
import { pathToFileURL } from "node:url";

const dir = resolve(process.argv[2] ?? "web/pkg");
const glue = await import(pathToFileURL(resolve(dir, "magcomp.js")).href);
glue.initSync({ module: readFileSync(resolve(dir, "magcomp_bg.wasm")) });
for (const samples of [10_000, 100_000, 1_000_000]) {
  const r = glue.bench_fit(samples, 5);
  const perSecond = (r.samples_per_s / 1e6).toFixed(1);
  console.log(`fit wasm:   ${String(samples).padStart(8)} samples  best ${r.best_ms.toFixed(2).padStart(8)} ms  ${perSecond.padStart(6)} M samples/s`);
}
for (const samples of [10_000, 100_000, 1_000_000]) {
  const r = glue.bench_estimate(samples, 3);
  console.log(`estimate wasm (auto, lag, robust, 1 regressor): ${String(samples).padStart(8)} samples  best ${r.best_ms.toFixed(2).padStart(8)} ms  (target for 1e6: 172 ms)`);
}
