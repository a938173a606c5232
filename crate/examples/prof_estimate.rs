fn main() {
    let start = std::time::Instant::now();
    let clock = move || start.elapsed().as_secs_f64() * 1000.0;
    let r = magcomp::pipeline::bench_estimate(200_000, 1, &clock).unwrap();
    println!("{:.1} ms", r.best_ms);
}
