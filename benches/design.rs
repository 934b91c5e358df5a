//! Latency of the design core, without Python: `cargo bench --bench design` (add `-- --quick` for a short run,
//! or `-- WORD` to run only the benchmarks whose name contains WORD).
//!
//! A std-only harness (no criterion, so `cargo test` does not compile a benchmarking framework): each benchmark
//! is warmed up, its batch size is calibrated so that one batch takes about 5 ms (2 ms with `--quick`), and it
//! is timed over 25 batches (5 with `--quick`). Reported: the MEDIAN over the batches of the time per call, the
//! fastest batch, and calls per second at the median. Inputs go through `std::hint::black_box` so nothing is
//! computed at compile time, and every result is checked before timing: the surfaces against values from an
//! independent NumPy/python-control transcription of the thesis's appendix routines (see `bench_design.py`).
//!
//! Cases: the flexible beam of Section 4.1 (`n = 4`), discretised here with `obdsmc::c2d` at `Ts = 0.02`;
//! `place_g` with poles `[0.5, 0.6, 0.7]` (4.2.3), `lqsmc` with `Q = I` and `Q = diag(7000, 250, 1, 1)` (4.2.4);
//! and the 3x3 worked examples of Section 3.5. `dare` is timed on the beam (`Q = I`, `R = 1`) and on the reduced
//! LQ problem `(Â, A₁₂, Q̂, Q₂₂)` that `lqsmc` solves inside; `CanonicalForm::new` and the `*_canonical` halves
//! of the surface routines split `place_g` / `lqsmc` into the transform and the rest.
//!
//! Run without `--bench` (as `cargo test --benches` does) it only checks the results and times one short batch.
//! With `--calls N` it calls each selected benchmark `N` times without timing, for an instruction count:
//! `valgrind --tool=callgrind --toggle-collect='*report*' target/release/deps/design-* --calls 1000 WORD`.

use std::hint::black_box;
use std::time::{Duration, Instant};

use nalgebra::{Complex, DMatrix, DVector};
use obdsmc::design::surface::column;
use obdsmc::design::surface::{lqsmc_canonical, place_g_canonical};
use obdsmc::{CanonicalForm, Route};

mod common;
use common::beam_continuous;

/// Relative agreement required with the independent transcription (as in `bench_design.py`).
const RTOL: f64 = 5e-8;
/// The latency target of one design call, in ns.
const TARGET_NS: f64 = 5_000.0;

struct Config {
    warmup: Duration,
    batch: Duration,
    batches: usize,
    filter: Option<String>,
    /// `--calls N`: call each selected benchmark exactly `N` times, untimed (for an instruction count under
    /// `valgrind --tool=callgrind`, which is steady on a shared machine where the clock is not).
    calls: Option<u64>,
}

struct Stat {
    median_ns: f64,
    min_ns: f64,
    per_batch: u64,
}

fn run<T>(cfg: &Config, mut f: impl FnMut() -> T) -> Stat {
    // Warm-up (caches, branch predictors, allocator, CPU clock) and a first estimate of the cost of a call.
    let start = Instant::now();
    let mut calls = 0u64;
    while start.elapsed() < cfg.warmup || calls < 10 {
        black_box(f());
        calls += 1;
    }
    let est = start.elapsed().as_secs_f64() / calls as f64;
    let per_batch = ((cfg.batch.as_secs_f64() / est).ceil() as u64).max(1);
    let mut times: Vec<f64> = (0..cfg.batches)
        .map(|_| {
            let t0 = Instant::now();
            for _ in 0..per_batch {
                black_box(f());
            }
            t0.elapsed().as_secs_f64() * 1e9 / per_batch as f64
        })
        .collect();
    times.sort_by(|a, b| a.total_cmp(b));
    let median_ns = if times.len() % 2 == 1 {
        times[times.len() / 2]
    } else {
        0.5 * (times[times.len() / 2 - 1] + times[times.len() / 2])
    };
    Stat {
        median_ns,
        min_ns: times[0],
        per_batch,
    }
}

#[inline(never)]
fn report<T>(cfg: &Config, name: &str, target: bool, f: impl FnMut() -> T) {
    if let Some(w) = &cfg.filter {
        if !name.contains(w.as_str()) {
            return;
        }
    }
    if let Some(n) = cfg.calls {
        let mut f = f;
        for _ in 0..n {
            black_box(f());
        }
        println!("{name:<46} {n} calls");
        return;
    }
    let s = run(cfg, f);
    let verdict = if !target {
        "-"
    } else if cfg.batches == 1 {
        "n/a" // smoke run: unoptimised build, one short batch
    } else if s.median_ns <= TARGET_NS {
        "yes"
    } else {
        "NO"
    };
    println!(
        "{name:<46} {:>10.0} {:>10.0} {:>12.0} {:>9} {verdict:>7}",
        s.median_ns,
        s.min_ns,
        1e9 / s.median_ns,
        s.per_batch
    );
}

fn rel(x: &DVector<f64>, want: &[f64]) -> f64 {
    let w = DVector::from_column_slice(want);
    (x - &w).norm() / w.norm()
}

fn check(what: &str, g: &DVector<f64>, want: &[f64]) {
    let e = rel(g, want);
    assert!(
        e <= RTOL,
        "{what}: G = {g:?} differs from the independent transcription {want:?} by {e:.3e}"
    );
}

fn real_poles(p: &[f64]) -> Vec<Complex<f64>> {
    p.iter().map(|&x| Complex::new(x, 0.0)).collect()
}

/// `(Â, A₁₂, Q̂, Q₂₂)`: the reduced LQ problem of `lqsmc.m`, formed as the appendix does.
fn reduced_lq(cf: &CanonicalForm, q: &DMatrix<f64>) -> (DMatrix<f64>, DMatrix<f64>, DMatrix<f64>, DMatrix<f64>) {
    let n = cf.n();
    let m = n - 1;
    let qw = cf.t.transpose() * q * &cf.t;
    let q22 = qw[(m, m)];
    let q12 = qw.view((0, m), (m, 1)).into_owned();
    let q21_over = q12.transpose() / q22;
    let a12 = DMatrix::from_column_slice(m, 1, cf.a12().as_slice());
    let qhat = qw.view((0, 0), (m, m)).into_owned() - &q12 * &q21_over;
    let qhat = (&qhat + qhat.transpose()) * 0.5;
    let ahat = cf.a11() - &a12 * &q21_over;
    (ahat, a12, qhat, DMatrix::from_element(1, 1, q22))
}

/// Desired-polynomial coefficients in the order `place_g_canonical` takes: lowest degree first, monic term omitted.
fn desired_coeffs(p: &[f64]) -> Vec<f64> {
    let mut c = vec![1.0]; // highest degree first while multiplying out
    for &z in p {
        let mut next = vec![0.0; c.len() + 1];
        for (i, &ci) in c.iter().enumerate() {
            next[i] += ci;
            next[i + 1] -= z * ci;
        }
        c = next;
    }
    c[1..].iter().rev().cloned().collect()
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let bench_mode = args.iter().any(|a| a == "--bench");
    let quick = args.iter().any(|a| a == "--quick");
    let calls = args.iter().position(|a| a == "--calls").map(|i| {
        args.get(i + 1)
            .and_then(|v| v.parse().ok())
            .expect("--calls N: a count")
    });
    let filter = args
        .iter()
        .enumerate()
        .find(|(i, a)| !a.starts_with("--") && (*i == 0 || args[i - 1] != "--calls"))
        .map(|(_, a)| a.clone());
    let cfg = if !bench_mode {
        Config {
            warmup: Duration::from_millis(1),
            batch: Duration::from_micros(200),
            batches: 1,
            filter,
            calls,
        }
    } else if quick {
        Config {
            warmup: Duration::from_millis(20),
            batch: Duration::from_millis(2),
            batches: 5,
            filter,
            calls,
        }
    } else {
        Config {
            warmup: Duration::from_millis(200),
            batch: Duration::from_millis(5),
            batches: 25,
            filter,
            calls,
        }
    };

    // ---- inputs ----
    let (ac, bc) = beam_continuous();
    let (phi, gam) = obdsmc::c2d(&ac, &bc, 0.02).expect("c2d of the beam");
    let gamma = DVector::from_column_slice(gam.as_slice());
    let gm = column(&gamma);
    let beam_poles = real_poles(&[0.5, 0.6, 0.7]);
    let q_eye = DMatrix::<f64>::identity(4, 4);
    let q_diag = DMatrix::from_diagonal(&DVector::from_column_slice(&[7000.0, 250.0, 1.0, 1.0]));
    let r1 = DMatrix::from_element(1, 1, 1.0);
    let a3 = DMatrix::from_row_slice(3, 3, &[1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 9.0, 8.0, 7.0]);
    let b3 = DVector::from_column_slice(&[1.0, 2.0, 3.0]);
    let b3m = column(&b3);
    let p3 = real_poles(&[0.1, 0.8]);
    let q3 = DMatrix::from_diagonal(&DVector::from_column_slice(&[1.0, 10.0, 100.0]));

    // ---- results are checked before anything is timed ----
    // G from the NumPy/python-control transcription of place_g.m / lqsmc.m (bench_design.py's peer).
    check(
        "place_g beam",
        &obdsmc::place_g(&phi, &gm, &beam_poles, Route::Auto).unwrap().row(),
        &[
            245.647559841128,
            31.140909979204523,
            1.1157302038759338,
            -0.122928168620132,
        ],
    );
    check(
        "lqsmc beam Q=I",
        &obdsmc::lqsmc(&phi, &gm, &q_eye, Route::Auto).unwrap().row(),
        &[
            0.8889670897569886,
            1.5621530606348557,
            0.9280769420518629,
            0.8512656213024474,
        ],
    );
    check(
        "lqsmc beam Q=diag",
        &obdsmc::lqsmc(&phi, &gm, &q_diag, Route::Auto).unwrap().row(),
        &[
            62.062237143839866,
            16.12129343922524,
            0.985580229803473,
            0.40171136567724286,
        ],
    );
    check(
        "place_g 3x3",
        &obdsmc::place_g(&a3, &b3m, &p3, Route::Auto).unwrap().row(),
        &[3.42, 0.995, -1.47],
    );
    check(
        "lqsmc 3x3",
        &obdsmc::lqsmc(&a3, &b3m, &q3, Route::Auto).unwrap().row(),
        &[2.3034584064832764, 0.6858554073856385, -0.8917230737515178],
    );
    let cf_beam = CanonicalForm::new(&phi, &gamma).unwrap();
    let c_beam = desired_coeffs(&[0.5, 0.6, 0.7]);
    assert!(
        rel(
            &place_g_canonical(&cf_beam, &c_beam).unwrap(),
            obdsmc::place_g(&phi, &gm, &beam_poles, Route::Canonical)
                .unwrap()
                .g
                .as_slice()
        ) < 1e-14,
        "place_g_canonical with the desired coefficients must reproduce place_g"
    );
    let red_eye = reduced_lq(&cf_beam, &q_eye);
    let red_diag = reduced_lq(&cf_beam, &q_diag);
    let p_beam = obdsmc::dare(&phi, &gam, &q_eye, &r1).unwrap();
    assert!(p_beam.residual < 1e-10, "dare beam residual {}", p_beam.residual);
    let mut iterations = vec![format!("beam n=4 {}", p_beam.iterations)];
    for (name, (ah, a12, qh, q22)) in [("Q=I", &red_eye), ("Q=diag", &red_diag)] {
        let s = obdsmc::dare(ah, a12, qh, q22).unwrap();
        assert!(s.residual < 1e-10, "reduced dare {name}: residual {}", s.residual);
        iterations.push(format!("reduced {name} {}", s.iterations));
    }
    // The closed loop A - BK whose spectral radius dare checks after the doubling (reduced problem, Q = I).
    let s_eye = obdsmc::dare(&red_eye.0, &red_eye.1, &red_eye.2, &red_eye.3).unwrap();
    let closed_eye = &red_eye.0 - &red_eye.1 * &s_eye.k;

    println!(
        "obdsmc design core, {} (median of {} batches of ~{:?} each; target <= {} ns for place_g / lqsmc)",
        if bench_mode {
            if quick {
                "quick run"
            } else {
                "full run"
            }
        } else {
            "smoke run (no --bench)"
        },
        cfg.batches,
        cfg.batch,
        TARGET_NS
    );
    let load = std::fs::read_to_string("/proc/loadavg").unwrap_or_default();
    let load: Vec<&str> = load.split_whitespace().take(3).collect();
    println!(
        "machine: {} logical CPUs, load average {} (other work on the machine inflates the times)",
        std::thread::available_parallelism().map(|n| n.get()).unwrap_or(0),
        load.join(" ")
    );
    println!(
        "beam: cond1(T) = {:.3e}; dare doubling iterations: {}",
        cf_beam.cond,
        iterations.join(", ")
    );
    println!(
        "{:<46} {:>10} {:>10} {:>12} {:>9} {:>7}",
        "benchmark", "median ns", "min ns", "calls/s", "calls/bt", "<=5us"
    );
    println!("{}", "-".repeat(46 + 11 * 2 + 13 + 10 + 8));

    for (route, tag) in [
        (Route::Auto, ""),
        (Route::Canonical, " canonical"),
        (Route::Regular, " regular"),
    ] {
        let target = route == Route::Auto;
        report(
            &cfg,
            &format!("place_g{tag} beam n=4, poles [0.5,0.6,0.7]"),
            target,
            || obdsmc::place_g(black_box(&phi), black_box(&gm), black_box(&beam_poles), route),
        );
        report(&cfg, &format!("place_g{tag} 3x3, poles [0.1,0.8]"), target, || {
            obdsmc::place_g(black_box(&a3), black_box(&b3m), black_box(&p3), route)
        });
        report(&cfg, &format!("lqsmc{tag} beam n=4, Q=I"), target, || {
            obdsmc::lqsmc(black_box(&phi), black_box(&gm), black_box(&q_eye), route)
        });
        report(
            &cfg,
            &format!("lqsmc{tag} beam n=4, Q=diag(7000,250,1,1)"),
            target,
            || obdsmc::lqsmc(black_box(&phi), black_box(&gm), black_box(&q_diag), route),
        );
        report(&cfg, &format!("lqsmc{tag} 3x3, Q=diag(1,10,100)"), target, || {
            obdsmc::lqsmc(black_box(&a3), black_box(&b3m), black_box(&q3), route)
        });
    }
    // Batches on the beam (one thread: rayon's pool of one; per-row cost, rows/s = 1e9 / ns).
    let one = rayon::ThreadPoolBuilder::new().num_threads(1).build().expect("pool");
    let qs: Vec<DMatrix<f64>> = (0..256)
        .map(|i| {
            DMatrix::from_diagonal(&DVector::from_fn(4, |j, _| {
                10f64.powf(((i * 7 + j * 13) % 60) as f64 / 10.0 - 2.0)
            }))
        })
        .collect();
    let ps: Vec<Vec<nalgebra::Complex<f64>>> = (0..256)
        .map(|i| {
            (0..3)
                .map(|j| nalgebra::Complex::new(-0.9 + 1.8 * (((i * 5 + j * 11) % 97) as f64) / 97.0, 0.0))
                .collect()
        })
        .collect();
    report(&cfg, "lqsmc_batch beam, 256 rows, 1 thread (per row)", false, || {
        one.install(|| obdsmc::lqsmc_batch(black_box(&phi), black_box(&gm), black_box(&qs), Route::Auto))
            .map(|r| r.len())
    });
    report(&cfg, "place_g_batch beam, 256 rows, 1 thread (per row)", false, || {
        one.install(|| obdsmc::place_g_batch(black_box(&phi), black_box(&gm), black_box(&ps), Route::Auto))
            .map(|r| r.len())
    });
    report(&cfg, "CanonicalForm::new   beam n=4", false, || {
        CanonicalForm::new(black_box(&phi), black_box(&gamma))
    });
    report(&cfg, "CanonicalForm::new   3x3", false, || {
        CanonicalForm::new(black_box(&a3), black_box(&b3))
    });
    report(&cfg, "place_g_canonical    beam (acker + G=[F 1]T^-1)", false, || {
        place_g_canonical(black_box(&cf_beam), black_box(&c_beam))
    });
    report(&cfg, "lqsmc_canonical      beam, Q=I", false, || {
        lqsmc_canonical(black_box(&cf_beam), black_box(&q_eye))
    });
    report(&cfg, "lqsmc_canonical      beam, Q=diag(7000,250,1,1)", false, || {
        lqsmc_canonical(black_box(&cf_beam), black_box(&q_diag))
    });
    let (ah, a12, qh, q22) = &red_eye;
    report(&cfg, "dare      reduced 3x3 of lqsmc beam, Q=I", false, || {
        obdsmc::dare(black_box(ah), black_box(a12), black_box(qh), black_box(q22))
    });
    let (ah, a12, qh, q22) = &red_diag;
    report(&cfg, "dare      reduced 3x3 of lqsmc beam, Q=diag", false, || {
        obdsmc::dare(black_box(ah), black_box(a12), black_box(qh), black_box(q22))
    });
    report(&cfg, "dare      beam n=4 (Phi, Gamma, I, 1)", false, || {
        obdsmc::dare(black_box(&phi), black_box(&gam), black_box(&q_eye), black_box(&r1))
    });
    report(&cfg, "eig::spectral_radius 3x3 (dare's final check)", false, || {
        obdsmc::eig::spectral_radius(black_box(&closed_eye))
    });
}
