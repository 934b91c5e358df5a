//! Throughput of the sweep kernel, without Python: `cargo bench --bench sweep` (add `-- --quick` for a short
//! run, `-- --threads N` to fix the thread count,
//! `-- --n N` for one model order, `-- --inputs 2` for the two-input, two-output variant (see `workload`), `-- --only-auto` to time the dispatched path alone, `-- --only-avx2` the AVX2 path alone,
//! `-- --variant metrics` for every metric instead of two, `-- --variant plant` for a plant axis of two plants, which
//! the kernel loads per lane).
//!
//! The standard workload of the README, built in Rust: the Section 4.1 beam (printed-sign damping, zero-order
//! hold at `Ts = 0.02`), the observer of Section 4.2.1 (eigenvalues `0.744 ± 0.667i`, `0.985 ± 0.015i`), surfaces
//! `G = lqsmc(Φ, Γ, I)` scaled element-wise by `1 + 0.01 ξ` (ξ from a fixed seed), `K = 0.25`, `φ = 1`, one sample
//! of observer-input delay, 250 samples, metrics `ise` and `max_abs_u`. The desired states here come from a
//! fixed LQ tracker (`Q = 10⁴ C'C + 10⁻⁵ I`, `R = 1`) rather than the Python `xd_lqr` search, which changes
//! nothing of the kernel's work. Reported: sample-steps per second (simulations × samples / wall time), best of
//! the repeats, for the model orders 4 (the beam) and 2, 8, 12 (lightly damped modes in rotation blocks, `G = Bᵀ`;
//! see `model`; `--n N` for one order), each with the dispatched vector unit, the AVX2 path and the baseline path
//! (on a tenth of the points), and one or all threads.
//!
//! Run without `--bench` (as `cargo test --benches` does) it only checks that a small sweep runs and agrees
//! between the two paths.

use std::time::Instant;

use nalgebra::{Complex, DMatrix, DVector};
use obdsmc::{Design, Isa, Metric, MetricSet, Options, Plan, Scenario, Values};

mod common;

/// Uniform in [-1, 1) from a seeded LCG, then a sum of 12 for a rough standard normal.
fn normal(seed: &mut u64) -> f64 {
    let mut s = 0.0;
    for _ in 0..12 {
        *seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        s += (*seed >> 11) as f64 / (1u64 << 53) as f64;
    }
    s - 6.0
}

/// The beam for `n = 4`; otherwise `n/2` lightly damped modes `0.97 e^{±iθ_k}`, `θ_k = 0.1 + 0.5 k/(n/2)`, in
/// 2x2 rotation blocks, with `B = C = (1, …, 1)`.
fn model(n: usize) -> (DMatrix<f64>, DVector<f64>, DVector<f64>) {
    if n == 4 {
        let (ac, bc) = common::beam_continuous();
        let (phi, gam) = obdsmc::c2d(&ac, &bc, 0.02).expect("c2d of the beam");
        let mut c = DVector::zeros(4);
        c[0] = 1.0;
        return (phi, DVector::from_column_slice(gam.as_slice()), c);
    }
    let mut a = DMatrix::zeros(n, n);
    for k in 0..n / 2 {
        let t = 0.1 + 0.5 * k as f64 / (n / 2) as f64;
        let (c, s) = (0.97 * t.cos(), 0.97 * t.sin());
        a.view_mut((2 * k, 2 * k), (2, 2))
            .copy_from(&DMatrix::from_row_slice(2, 2, &[c, -s, s, c]));
    }
    (a, DVector::from_element(n, 1.0), DVector::from_element(n, 1.0))
}

/// What a workload asks of the kernel beyond the plain sweep (`--variant`).
#[derive(Clone, Copy, PartialEq, Eq, Debug)]
enum Variant {
    /// Two metrics, one shared plant.
    Plain,
    /// Every metric (`--variant metrics`).
    EveryMetric,
    /// A plant axis of two plants (`A` and `0.999 A`) over half the surfaces, so that the kernel loads the plant per
    /// lane (`--variant plant`). The second plant's points diverge late in the run (near sample 194 on the beam), as
    /// in `bench_sweep_options.py`: the lanes of a group then part ways.
    PlantAxis,
}

fn workload_of(n: usize, sims: usize, inputs: usize, variant: Variant) -> Plan {
    let (a, b, c) = model(n);
    let poles: Vec<Complex<f64>> = match n {
        4 => vec![
            Complex::new(0.744, 0.667),
            Complex::new(0.744, -0.667),
            Complex::new(0.985, 0.015),
            Complex::new(0.985, -0.015),
        ],
        _ => (0..n)
            .map(|i| Complex::new(0.5 + 0.3 * i as f64 / n as f64, 0.0))
            .collect(),
    };
    let c_row = DMatrix::from_row_slice(1, n, c.as_slice());
    let (h, _) = obdsmc::observer_gain(&a, &c_row, &poles).expect("observer");
    let h = DVector::from_column_slice(h.as_slice());
    // lqsmc on the beam; G = Bᵀ on the rotation models (their canonical forms are too ill-conditioned for the
    // reduced Riccati equation at n = 12, and G = Bᵀ keeps Conditions 1-2).
    let g0 = if n == 4 {
        // The canonical route: the surface the workload has always used, bit for bit.
        let b_col = DMatrix::from_column_slice(n, 1, b.as_slice());
        obdsmc::lqsmc(&a, &b_col, &DMatrix::identity(n, n), obdsmc::Route::Canonical)
            .expect("lqsmc")
            .row()
    } else {
        b.clone()
    };
    let steps = 250;
    let q = &c * c.transpose() * 1e4 + DMatrix::identity(n, n) * 1e-5;
    let lq = obdsmc::dlqr(
        &a,
        &DMatrix::from_column_slice(n, 1, b.as_slice()),
        &q,
        &DMatrix::identity(1, 1),
    )
    .expect("dlqr");
    let kx = DVector::from_iterator(n, lq.k.iter().cloned());
    let acl = &a - &b * kx.transpose();
    let dc = (c.transpose() * (DMatrix::identity(n, n) - &acl).lu().solve(&b).expect("dc gain"))[0];
    let mut x = DVector::zeros(n);
    let mut xd = Vec::with_capacity((steps + 1) * n);
    for _ in 0..=steps {
        xd.extend(x.iter());
        x = &acl * &x + &b * (1.0 / dc);
    }
    let other = obdsmc::Plant {
        a: &a * 0.999,
        b: DMatrix::from_column_slice(n, 1, b.as_slice()),
        c: DMatrix::from_row_slice(1, n, c.as_slice()),
    };
    let mut design = Design::siso(a, &b, &c, &h, &g0, 0.25, 1.0);
    if inputs == 2 {
        // Two inputs and two outputs (`--inputs 2`): a second actuator on the last state and a second sensor on
        // it, the observer's second column zero (A - H C that of one output) and a second sliding row e_nᵀ, so that
        // G B = [[g b, g e_n], [b_n, 1]] is well conditioned.
        let mut b2 = DMatrix::zeros(n, 2);
        b2.set_column(0, &b);
        b2[(n - 1, 1)] = 1.0;
        let mut c2 = DMatrix::zeros(2, n);
        c2.set_row(0, &c.transpose());
        c2[(1, n - 1)] = 1.0;
        let mut h2 = DMatrix::zeros(n, 2);
        h2.set_column(0, &h);
        let mut g2 = DMatrix::zeros(2, n);
        g2.set_row(0, &g0.transpose());
        g2[(1, n - 1)] = 1.0;
        design = Design {
            b: b2,
            c: c2,
            h: h2,
            g: g2,
            k: vec![0.25; 2],
            phi: vec![1.0; 2],
            ..design
        };
    }
    let m = inputs;
    let gr: Vec<f64> = (0..m * n).map(|ij| design.g[(ij / n, ij % n)]).collect();
    let mut seed = 20261212u64;
    let sims = if variant == Variant::PlantAxis { sims / 2 } else { sims };
    let rows: Vec<f64> = (0..sims * m * n)
        .map(|i| gr[i % (m * n)] * (1.0 + 0.01 * normal(&mut seed)))
        .collect();
    let base = Scenario {
        ts: 0.02,
        xd: Some(xd),
        options: Options {
            observer_delay: 1,
            ..Options::default()
        },
        ..Scenario::new(design)
    };
    let metrics = if variant == Variant::EveryMetric {
        MetricSet::new(&Metric::ALL)
    } else {
        MetricSet::new(&[Metric::Ise, Metric::MaxAbsU])
    }
    .expect("metrics");
    let mut groups = vec![vec![Values::G { m, n, rows }]];
    if variant == Variant::PlantAxis {
        assert_eq!(m, 1, "the plant axis variant is of one input");
        let own = obdsmc::Plant {
            a: base.design.a.clone(),
            b: base.design.b.clone(),
            c: base.design.c.clone(),
        };
        groups.push(vec![Values::Plant(vec![own, other])]);
    }
    Plan::new(&base, groups, metrics).expect("plan")
}

/// CPU time of this process so far (every thread, finished ones too), in seconds: `utime + stime` of
/// `/proc/self/stat` in clock ticks of 1/100 s (Linux's `USER_HZ` on x86), or `None` elsewhere. Other load on a
/// shared machine disturbs it much less than the wall clock.
fn cpu_seconds() -> Option<f64> {
    let stat = std::fs::read_to_string("/proc/self/stat").ok()?;
    // The fields after the command name, which is in parentheses and may hold spaces.
    let rest = &stat[stat.rfind(')')? + 2..];
    let fields: Vec<&str> = rest.split_whitespace().collect();
    let ticks = fields.get(11)?.parse::<u64>().ok()? + fields.get(12)?.parse::<u64>().ok()?;
    Some(ticks as f64 / 100.0)
}

/// Sample-steps per second of wall time (best of the repeats) and per CPU-second (of the same repeat).
fn throughput(plan: &Plan, isa: Isa, repeats: usize) -> ((f64, Option<f64>), Vec<f64>, Vec<i64>) {
    let sims = plan.len();
    let mut out = vec![0.0; sims * plan.metrics().len()];
    let mut div = vec![0; sims];
    let (mut best, mut best_cpu) = (f64::INFINITY, f64::INFINITY);
    for _ in 0..repeats {
        let c0 = cpu_seconds();
        let t0 = Instant::now();
        plan.run(0, &mut out, &mut div, isa).expect("run");
        best = best.min(t0.elapsed().as_secs_f64());
        if let (Some(a), Some(b)) = (c0, cpu_seconds()) {
            best_cpu = best_cpu.min(b - a);
        }
    }
    let steps = sims as f64 * 250.0;
    ((steps / best, best_cpu.is_finite().then(|| steps / best_cpu)), out, div)
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let bench_mode = args.iter().any(|a| a == "--bench");
    let quick = args.iter().any(|a| a == "--quick");
    let threads = args
        .iter()
        .position(|a| a == "--threads")
        .and_then(|i| args.get(i + 1))
        .map(|t| t.parse::<usize>().expect("--threads N"));
    let orders: Vec<usize> = match args.iter().position(|a| a == "--n").and_then(|i| args.get(i + 1)) {
        Some(n) => vec![n.parse().expect("--n N")],
        None => vec![2, 4, 8, 12],
    };
    let inputs: usize = args
        .iter()
        .position(|a| a == "--inputs")
        .and_then(|i| args.get(i + 1))
        .map_or(1, |t| t.parse::<usize>().expect("--inputs 1|2"));
    let variant = match args.iter().position(|a| a == "--variant").and_then(|i| args.get(i + 1)) {
        None => Variant::Plain,
        Some(v) if v == "plain" => Variant::Plain,
        Some(v) if v == "metrics" => Variant::EveryMetric,
        Some(v) if v == "plant" => Variant::PlantAxis,
        Some(v) => panic!("--variant plain|metrics|plant, got {v}"),
    };
    let all = std::thread::available_parallelism().map_or(1, |n| n.get());
    // `--only-auto`: time the dispatched path alone (for profilers and `perf stat`).
    let only_auto = args.iter().any(|a| a == "--only-auto");
    let only_avx2 = args.iter().any(|a| a == "--only-avx2");
    if !bench_mode {
        for (m, variant) in [
            (1, Variant::Plain),
            (2, Variant::Plain),
            (1, Variant::EveryMetric),
            (2, Variant::EveryMetric),
            (1, Variant::PlantAxis),
        ] {
            let plan = workload_of(4, 100, m, variant);
            let (_, a, da) = throughput(&plan, Isa::Auto, 1);
            let (_, b, db) = throughput(&plan, Isa::Baseline, 1);
            assert!(a.iter().zip(&b).all(|(x, y)| x.to_bits() == y.to_bits()) && da == db);
            if variant == Variant::PlantAxis {
                // The second plant (0.999 A) diverges late in the run, beside the first, which settles.
                let late = da.iter().filter(|&&d| d > 32).count();
                assert!(
                    late == da.len() / 2 && da.iter().all(|&d| d == -1 || d > 32),
                    "the plant axis: half the points should diverge after the first block"
                );
            } else {
                assert!(
                    da.iter().all(|&d| d == -1),
                    "the standard workload should not diverge (m = {m}, {variant:?})"
                );
            }
        }
        println!("sweep bench: check only (run `cargo bench --bench sweep` to time)");
        return;
    }
    let sims = if quick { 20_000 } else { 200_000 };
    let repeats = if quick { 2 } else { 5 };
    println!(
        "sweep kernel: {} simulations x 250 samples, {inputs} input(s), {variant:?}, best of {repeats}; vector unit {}, \
         {} lanes; {} cores",
        sims,
        obdsmc::simd_level(),
        obdsmc::LANES,
        all
    );
    let thread_counts: Vec<usize> = match threads {
        Some(t) => vec![t],
        None => vec![1, all],
    };
    for &n in &orders {
        let plan = workload_of(n, sims, inputs, variant);
        for &t in &thread_counts {
            let pool = rayon::ThreadPoolBuilder::new().num_threads(t).build().expect("pool");
            let isa = if only_avx2 { Isa::Avx2 } else { Isa::Auto };
            let (auto, a, _) = pool.install(|| throughput(&plan, isa, repeats));
            let per_cpu = auto
                .1
                .map_or(String::new(), |c| format!(", {:8.1} M per CPU-second", c / 1e6));
            if only_auto || only_avx2 {
                println!(
                    "n = {n:2}, {t} thread(s): {:8.1} M sample-steps/s ({}){per_cpu}",
                    auto.0 / 1e6,
                    obdsmc::simd_level()
                );
                continue;
            }
            let (avx2, b2, _) = pool.install(|| throughput(&plan, Isa::Avx2, repeats));
            // The baseline path (one lane at a time, software FMA where the CPU has none) is slow: a tenth of the
            // points, checked against the same points of the vector run.
            let part = plan.len() / 10;
            let mut b = vec![0.0; part * plan.metrics().len()];
            let mut db = vec![0; part];
            let t0 = Instant::now();
            pool.install(|| plan.run(0, &mut b, &mut db, Isa::Baseline))
                .expect("run");
            let base = part as f64 * 250.0 / t0.elapsed().as_secs_f64();
            let same = a.iter().zip(&b2).all(|(x, y)| x.to_bits() == y.to_bits())
                && a.iter().zip(&b).all(|(x, y)| x.to_bits() == y.to_bits());
            println!(
                "n = {n:2}, {t} thread(s): {:8.1} M sample-steps/s ({}){per_cpu}, {:8.1} M avx2, {:8.1} M \
                 baseline; bit-identical: {same}",
                auto.0 / 1e6,
                obdsmc::simd_level(),
                avx2.0 / 1e6,
                base / 1e6
            );
            assert!(same, "the vector and baseline paths differ");
        }
    }
}
