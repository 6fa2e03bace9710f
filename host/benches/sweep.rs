//! The generic CSR Bellman sweep against scipy's on the same folders (issue 17, items 1
//! and 5), and reading a large MDP folder.
//!
//! The folders live in `$HWIRL_SWEEP_DIR` (default: `sweep-mdp` in the system's temporary
//! folder) and are written on the first run: `highway` (the exported highway, with a dense
//! reward) and `grid256` (the 256 x 256 slippery gridworld, slip 0.3, with its macrocell
//! reward), each with `reward.csv`; `grid512` (4.2 million transitions) for the reading
//! benchmark. The sweeps are timed on the MDPs as read back from the folders, the data
//! scipy reads. `host/bench-peer/sweep_vs_scipy.sh` runs this and scipy's side back to
//! back and prints the ratio (see BENCHMARKS.md).
//!
//! * `sweep_NAME/hwirl`: `SparseMdp::backup_max` on rayon's default pool;
//! * `sweep_NAME/hwirl_1_thread`: the same on a pool of one thread;
//! * `sweep_NAME/q_then_max`: the sweep before issue 17 (all q-values into a vector
//!   allocated per sweep, then the maximum over each state's row);
//! * `sweep_scale/gridN_compact` and `sweep_scale/gridN_plain`: `backup_max` on the N x N
//!   slippery gridworld (N = 256, 1024; built in memory, not read from a folder) in
//!   `SparseMdp`'s compact layout (successors as `i16` differences from their state,
//!   probabilities as byte indices into a table of the distinct values: 3 bytes a
//!   transition) and in the plain one (`u32` and `f64`: 12 bytes); the same bits either
//!   way. Per transition, 1024 x 1024 against 256 x 256 is the cost curve's flatness
//!   (issue 17, item 4);
//! * `read_folder/grid512`: `read_folder` of the 512 x 512 gridworld;
//! * `hot_loops/*` (issue 23): the solvers' inner loops that allocated per call, with the
//!   allocations of one call printed: `HighwayMdp::expect_policy` (one Krylov operator
//!   application of `solve --highway --method pi`), policy iteration on the highway
//!   (factored and generic, the sweep folder's dense reward, gamma 0.999, tolerance 1e-9
//!   of the value scale) and on the 128 x 128 slippery gridworld (multilevel), and the
//!   factored soft backup of maximum causal entropy's soft value iteration;
//! * `solve_highway/vi_generic` and `solve_highway/vi_factored`: the whole value iteration
//!   of `hwirl solve` (the sweep folder's highway and dense reward, gamma 0.999, tolerance
//!   1e-9 of the value scale, from zero), on the MDP as read back and on `HighwayMdp`.

use std::alloc::{GlobalAlloc, Layout, System};
use std::hint::black_box;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Duration;

use criterion::{Criterion, criterion_group, criterion_main};
use hwirl::core::highway::TrafficModel;
use hwirl::core::start::StartModel;
use hwirl::eval::slippery_gridworld;
use hwirl::folder::CsvFile;
use hwirl::folder::{read_folder, read_reward, write_highway, write_mdp, write_reward};
use hwirl::learn::{SoftBackup, SoftReward};
use hwirl::mdp::{HighwayMdp, Mdp, Reward};
use hwirl::solve::{PiConfig, ViConfig, policy_iteration, value_iteration};

/// Counts allocations, to check that a sweep makes none.
struct Counting;

static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

// SAFETY: forwards to the system allocator unchanged, only counting calls.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        // SAFETY: the caller's contract is passed on as is.
        unsafe { System.alloc(layout) }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: as above.
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

/// The discount of every sweep (any value in `[0, 1)` costs the same).
const GAMMA: f64 = 0.999;

fn folder_root() -> PathBuf {
    std::env::var_os("HWIRL_SWEEP_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| std::env::temp_dir().join("sweep-mdp"))
}

/// Write the folder `name` unless it is there already.
fn ensure_folder(name: &str) -> PathBuf {
    let dir = folder_root().join(name);
    if dir.join("reward.csv").exists() {
        return dir;
    }
    eprintln!("writing {}", dir.display());
    match name {
        "highway" => {
            write_highway(&dir, &TrafficModel::DEFAULT, &StartModel::DEFAULT)
                .expect("write the highway");
            // A dense reward: the generic sweep does not use a reward's sparsity.
            let r: Vec<f64> = (0..25_000)
                .map(|i| ((i * 7919) % 1000) as f64 / 1000.0 - 0.5)
                .collect();
            write_reward(&dir.join("reward.csv"), &r, 5).expect("write the reward");
        }
        _ => {
            let side = name.trim_start_matches("grid").parse().expect("gridNNN");
            let grid = slippery_gridworld(side, 0.3, 1).expect("a gridworld");
            write_mdp(&dir, &grid.mdp).expect("write the gridworld");
            write_reward(&dir.join("reward.csv"), grid.reward.values(), 4)
                .expect("write the reward");
        }
    }
    dir
}

/// The values every sweep starts from (the Python side uses the same).
fn start_values(states: usize) -> Vec<f64> {
    (0..states).map(|s| (s % 97) as f64 * 1e-3).collect()
}

fn sweeps(c: &mut Criterion) {
    let one = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .expect("a pool of one thread");
    for name in ["highway", "grid256"] {
        let dir = ensure_folder(name);
        let mdp = read_folder(&dir).expect("read the folder").mdp;
        let (ns, na) = (mdp.num_states(), mdp.num_actions());
        let r = read_reward(&CsvFile::read(&dir.join("reward.csv")).unwrap(), ns, na).unwrap();
        let r = Reward::new(r, na).expect("a reward per pair");
        let v = start_values(ns);
        let mut out = vec![0.0; ns];

        // One sweep's values, for the Python side to compare with scipy's.
        mdp.backup_max(&v, &r, GAMMA, &mut out);
        let bytes: Vec<u8> = out.iter().flat_map(|x| x.to_le_bytes()).collect();
        std::fs::write(dir.join("hwirl_sweep.f64"), bytes).expect("write one sweep");
        for _ in 0..10 {
            mdp.backup_max(black_box(&v), &r, GAMMA, &mut out);
        }
        let before = ALLOCATIONS.load(Ordering::Relaxed);
        for _ in 0..100 {
            mdp.backup_max(black_box(&v), &r, GAMMA, &mut out);
        }
        let allocations = ALLOCATIONS.load(Ordering::Relaxed) - before;
        println!(
            "{name}: {ns} states x {na} actions, {} transitions; {allocations} allocations in 100 sweeps",
            mdp.num_entries()
        );

        let mut g = c.benchmark_group(format!("sweep_{name}"));
        g.bench_function("hwirl", |b| {
            b.iter(|| mdp.backup_max(black_box(&v), &r, GAMMA, &mut out))
        });
        g.bench_function("hwirl_1_thread", |b| {
            one.install(|| b.iter(|| mdp.backup_max(black_box(&v), &r, GAMMA, &mut out)))
        });
        g.bench_function("q_then_max", |b| {
            b.iter(|| {
                let mut q = vec![0.0; mdp.num_pairs()];
                one.install(|| mdp.q_values(black_box(&v), r.values(), GAMMA, &mut q));
                for (o, row) in out.iter_mut().zip(q.chunks_exact(na)) {
                    *o = row.iter().copied().fold(f64::NEG_INFINITY, f64::max);
                }
            })
        });
        g.finish();
    }
}

fn scale(c: &mut Criterion) {
    let mut g = c.benchmark_group("sweep_scale");
    g.sample_size(20);
    for side in [256, 1024] {
        let grid = slippery_gridworld(side, 0.3, 1).expect("a gridworld");
        let table = grid.mdp;
        let r = grid.reward;
        let plain = table.clone().with_plain_layout();
        let v = start_values(table.num_states());
        let mut out = vec![0.0; table.num_states()];
        println!(
            "grid{side}: {} transitions, {} bytes compact, {} plain",
            table.num_entries(),
            table.transition_bytes(),
            plain.transition_bytes()
        );
        for (form, mdp) in [("compact", &table), ("plain", &plain)] {
            g.bench_function(format!("grid{side}_{form}"), |b| {
                b.iter(|| mdp.backup_max(black_box(&v), &r, GAMMA, &mut out))
            });
        }
    }
    g.finish();
}

fn reading(c: &mut Criterion) {
    let dir = ensure_folder("grid512");
    let rows = count_rows(&dir.join("transitions.csv"));
    println!("grid512: transitions.csv has {rows} rows");
    let mut g = c.benchmark_group("read_folder");
    g.sample_size(10).measurement_time(Duration::from_secs(20));
    g.bench_function("grid512", |b| {
        b.iter(|| read_folder(black_box(&dir)).expect("read"))
    });
    g.finish();
}

fn count_rows(path: &Path) -> usize {
    let text = std::fs::read(path).expect("read transitions.csv");
    text.iter().filter(|&&b| b == b'\n').count() - 1
}

/// Allocations of one call of `f` (after one call to warm up).
fn allocations_of(mut f: impl FnMut()) -> usize {
    f();
    let before = ALLOCATIONS.load(Ordering::Relaxed);
    f();
    ALLOCATIONS.load(Ordering::Relaxed) - before
}

fn hot_loops(c: &mut Criterion) {
    let dir = ensure_folder("highway");
    let sparse = read_folder(&dir).expect("read the folder").mdp;
    let highway = HighwayMdp::default();
    let (ns, na) = (sparse.num_states(), sparse.num_actions());
    let r = read_reward(&CsvFile::read(&dir.join("reward.csv")).unwrap(), ns, na).unwrap();
    let r = Reward::new(r, na).expect("a reward per pair");
    let vi = ViConfig::new(GAMMA, 1e-9 * r.max_abs() / (1.0 - GAMMA), 10_000_000);
    let pi = PiConfig::new(&vi);
    let v = start_values(ns);
    let policy: Vec<u8> = (0..ns).map(|s| ((s * 7 + s / 13) % na) as u8).collect();
    let mut out = vec![0.0; ns];
    let mut q = vec![0.0; ns * na];
    let soft = SoftReward::new(r.values().to_vec(), na).expect("one reward per pair");
    let grid = slippery_gridworld(128, 0.3, 1).expect("a gridworld");
    let grid_vi = ViConfig::new(
        vi.gamma,
        1e-6 * grid.reward.max_abs() / (1.0 - GAMMA),
        vi.max_sweeps,
    );
    let grid_pi = PiConfig::new(&grid_vi);

    let counts = [
        (
            "expect_policy_factored_highway",
            allocations_of(|| highway.expect_policy(&v, &policy, GAMMA, &mut out)),
        ),
        (
            "soft_backup_factored_highway",
            allocations_of(|| highway.soft_backup(&v, &soft, GAMMA, &mut q, &mut out)),
        ),
        (
            "pi_factored_highway",
            allocations_of(|| drop(policy_iteration(&highway, &r, &pi, None))),
        ),
        (
            "pi_generic_highway",
            allocations_of(|| drop(policy_iteration(&sparse, &r, &pi, None))),
        ),
        (
            "pi_grid128_multilevel",
            allocations_of(|| drop(policy_iteration(&grid.mdp, &grid.reward, &grid_pi, None))),
        ),
    ];
    for (name, n) in counts {
        println!("hot_loops/{name}: {n} allocations in one call");
    }
    let p = policy_iteration(&highway, &r, &pi, None).expect("pi");
    println!("policy iteration on the highway: {:?}", p.stats);

    // The whole value iteration of `hwirl solve` on the highway, generic and factored.
    let mut g = c.benchmark_group("solve_highway");
    g.bench_function("vi_generic", |b| {
        b.iter(|| value_iteration(&sparse, black_box(&r), &vi, None).unwrap())
    });
    g.bench_function("vi_factored", |b| {
        b.iter(|| value_iteration(&highway, black_box(&r), &vi, None).unwrap())
    });
    g.finish();

    let mut g = c.benchmark_group("hot_loops");
    g.bench_function("expect_policy_factored_highway", |b| {
        b.iter(|| highway.expect_policy(black_box(&v), &policy, GAMMA, &mut out))
    });
    g.bench_function("soft_backup_factored_highway", |b| {
        b.iter(|| highway.soft_backup(black_box(&v), &soft, GAMMA, &mut q, &mut out))
    });
    g.bench_function("pi_factored_highway", |b| {
        b.iter(|| policy_iteration(&highway, black_box(&r), &pi, None))
    });
    g.bench_function("pi_generic_highway", |b| {
        b.iter(|| policy_iteration(&sparse, black_box(&r), &pi, None))
    });
    g.sample_size(10);
    g.bench_function("pi_grid128_multilevel", |b| {
        b.iter(|| policy_iteration(&grid.mdp, black_box(&grid.reward), &grid_pi, None))
    });
    g.finish();
}

criterion_group!(benches, sweeps, scale, reading, hot_loops);
criterion_main!(benches);
