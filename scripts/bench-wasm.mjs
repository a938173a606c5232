// Times the fit and the delimited-text and DataFlash readers as WebAssembly under node (the same
// bench::bench_fit, bench::bench_estimate, log::delimited::bench::bench_read and
// log::dataflash::bench::bench_read as natively) and prints the numbers. Usage: node
// scripts/bench-wasm.mjs DIR, where DIR (default target/bench-wasm) holds a wasm-pack --target web
// build named magcomp with the crate's `bench` feature (scripts/bench.sh builds it; the page's
// web/pkg has no benchmarks).
import { readFileSync } from "node:fs";
import { resolve } from "node:path";
import { pathToFileURL } from "node:url";

const dir = resolve(process.argv[2] ?? "target/bench-wasm");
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
for (const rows of [100_000, 1_000_000]) {
  const r = glue.bench_read_csv(rows, 3);
  const mb = (r.bytes / 1e6).toFixed(1);
  console.log(`read csv wasm: ${String(rows).padStart(8)} rows (${mb} MB)  best ${r.best_ms.toFixed(1).padStart(8)} ms  ${r.mb_per_s.toFixed(0).padStart(5)} MB/s  (target: 400 MB/s on one thread)`);
}
for (const seconds of [600, 3600]) {
  const r = glue.bench_read_dataflash(seconds, 3);
  const mb = (r.bytes / 1e6).toFixed(1);
  console.log(`read dataflash wasm: ${String(seconds).padStart(5)} s of flight, ${r.rows} messages (${mb} MB)  best ${r.best_ms.toFixed(1).padStart(8)} ms  ${r.mb_per_s.toFixed(0).padStart(5)} MB/s`);
}
