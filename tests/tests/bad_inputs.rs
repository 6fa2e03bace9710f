//! The bad-input matrix (issue 15, item 5): every reader of a file from outside, fed every
//! class of bad input, through the binary a user runs, under a 1 GiB address-space limit.
//! Each run must exit 1 with one line on stderr, add no file, and end within the time
//! limit; the worst time and peak memory of each class are printed (`--nocapture`) for
//! README's "Reliability" table.
//!
//! The binaries are those of the same build (`target/debug/hwirl`, `hwirl-fw`, next to
//! this test's own folder; `cargo test --workspace` builds them), or those in
//! `HWIRL_BIN_DIR` (e.g. `target/release`, as measured for the README).
//!
//! Adding a reader is one line in [`readers`]: how the user reaches it (the command, with
//! `FILE` where the bad file goes) and what a valid file of it holds. Adding a class is one
//! line in [`classes`] and, where it needs the reader's content, one arm in [`content`].

use std::collections::BTreeSet;
use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

mod common;
use common::bin;

/// The address-space limit of every run.
const ADDRESS_SPACE: u64 = 1 << 30;
/// The time limit of every run (asserted with room for a shared, loaded machine: a run
/// over [`TIME_LIMIT`] is reported, one over five times it fails the test).
const TIME_LIMIT: Duration = Duration::from_secs(2);
/// The peak resident memory of every bad run, in KiB. The worst measured is 11.4 MiB
/// (README's table): a reader that sized a table from a bomb's header or length before
/// checking its budget would take hundreds of MiB (or hit [`ADDRESS_SPACE`] and fail
/// otherwise).
const PEAK_LIMIT_KIB: i64 = 64 << 10;
/// The bad runs of the matrix (readers x the classes that apply to each), as README's
/// "Reliability" section counts them: a reader or class added or lost changes it.
const BAD_RUNS: usize = 206;

/// The content of a reader's valid file.
#[derive(Clone, Copy)]
enum Valid {
    /// A CSV file: the header and one valid data row.
    Csv(&'static str, &'static str),
    /// A text file (a PEM key, a TOML configuration).
    Text(&'static str),
    /// A binary file (an image, a flash file), made by the setup.
    Bytes(&'static str),
}

/// A reader: which binary, its arguments (`FILE` is the bad file), the valid content, and
/// the file size limit (for the length bomb).
struct Reader {
    name: &'static str,
    bin: &'static str,
    args: &'static str,
    valid: Valid,
    limit: u64,
}

const CSV_LIMIT: u64 = hwirl::io::MAX_CSV_BYTES;
const IMAGE_LIMIT: u64 = hwirl_core::image::MAX_IMAGE_LEN as u64;

/// Every reader of a file from outside, as its user reaches it.
fn readers() -> Vec<Reader> {
    use Valid::*;
    let r = |name, bin, args, valid, limit| Reader {
        name,
        bin,
        args,
        valid,
        limit,
    };
    vec![
        r(
            "MDP transitions.csv",
            "hwirl",
            "solve --mdp FILE/.. --reward r.csv --out out",
            Csv("state,action,next_state,probability", "0,0,0,1"),
            CSV_LIMIT,
        ),
        r(
            "MDP start.csv",
            "hwirl",
            "solve --mdp FILE/.. --reward r.csv --out out",
            Csv("state,probability", "0,1"),
            CSV_LIMIT,
        ),
        r(
            "MDP features.csv",
            "hwirl",
            "solve --mdp FILE/.. --reward r.csv --out out",
            Csv("state,f0", "0,0.5"),
            CSV_LIMIT,
        ),
        r(
            "demonstrations",
            "hwirl",
            "irl --mdp m --demos FILE --out out",
            Csv("episode,t,state,action", "0,0,0,0"),
            CSV_LIMIT,
        ),
        r(
            "policy",
            "hwirl",
            "drive --policy FILE --steps 10",
            Csv("state,action", "0,2"),
            CSV_LIMIT,
        ),
        r(
            "reward",
            "hwirl",
            "solve --mdp m --reward FILE --out out",
            Csv("state,action,reward", "0,0,1"),
            CSV_LIMIT,
        ),
        r(
            "recording",
            "hwirl",
            "render --demo FILE --out out.svg",
            Csv("t,lane,d1,d2,d3,action", "0,2,9,9,9,2"),
            CSV_LIMIT,
        ),
        r(
            "configuration",
            "hwirl",
            "reproduce --config FILE --set demo_steps=60 --set eval_steps=60 --set learn.irl.max_iterations=1 --no-strips --no-images --out out",
            Text("seed = 2\ngamma = 0.99\n[traffic]\np = [0.2, 0.3, 0.4]\n"),
            hwirl::io::MAX_TEXT_BYTES,
        ),
        r(
            "secret key",
            "hwirl",
            "export --rules LM3 --key FILE --seq 1 --out out.hwi",
            Text(include_str!("../../core/testdata/example.pem")),
            hwirl::io::MAX_TEXT_BYTES,
        ),
        r(
            "public key",
            "hwirl",
            "inspect ok.hwi --pubkey FILE",
            Text(include_str!("../../core/testdata/example.pub.pem")),
            hwirl::io::MAX_TEXT_BYTES,
        ),
        r(
            "image (inspect)",
            "hwirl",
            "inspect FILE",
            Bytes("ok.hwi"),
            IMAGE_LIMIT,
        ),
        r(
            "image (drive)",
            "hwirl",
            "drive --image FILE --steps 10",
            Bytes("ok.hwi"),
            IMAGE_LIMIT,
        ),
        r(
            "firmware public key",
            "hwirl-fw",
            "drive --flash out.bin --pubkey FILE --ticks 10",
            Text(include_str!("../../core/testdata/example.pub.pem")),
            4096,
        ),
        r(
            "flash file",
            "hwirl-fw",
            "drive --flash FILE --dev-key --ticks 10",
            Bytes("flash.bin"),
            hwirl_fw::layout::FLASH_LEN as u64,
        ),
    ]
}

/// The classes of bad input.
fn classes() -> &'static [&'static str] {
    &[
        "empty",
        "header only",
        "wrong header",
        "binary",
        "BOM",
        "NaN",
        "inf",
        "negative",
        "huge number",
        "duplicate",
        "ragged row",
        "width bomb",
        "length bomb",
        "directory",
        "FIFO",
        "/dev/zero",
    ]
}

/// What a bad file of `class` for `reader` is; `None` where the class means nothing for
/// the reader (a header for an image).
enum Bad {
    Bytes(Vec<u8>),
    /// A sparse file of this many bytes (no disk used).
    Sparse(u64),
    Dir,
    Fifo,
    DevZero,
}

fn content(reader: &Reader, class: &str, dir: &Path) -> Option<Bad> {
    let noise: Vec<u8> = (0..4096u32)
        .map(|i| (i.wrapping_mul(2_654_435_761) >> 13) as u8)
        .collect();
    match class {
        "empty" => return Some(Bad::Bytes(Vec::new())),
        "binary" => return Some(Bad::Bytes(noise)),
        "length bomb" => return Some(Bad::Sparse(reader.limit + 1)),
        "directory" => return Some(Bad::Dir),
        "FIFO" => return Some(Bad::Fifo),
        "/dev/zero" => return Some(Bad::DevZero),
        _ => {}
    }
    let text = |s: String| Some(Bad::Bytes(s.into_bytes()));
    match reader.valid {
        Valid::Csv(header, row) => {
            let fields: Vec<&str> = row.split(',').collect();
            let with = |i: usize, v: &str| {
                let mut f = fields.clone();
                f[i] = v;
                f.join(",")
            };
            let last = fields.len() - 1;
            match class {
                "header only" => text(format!("{header}\n")),
                "wrong header" => text(format!("{}x\n{row}\n", header)),
                "BOM" => text(format!("\u{feff}{header}\n{row}\n")),
                "NaN" => text(format!("{header}\n{}\n", with(last, "NaN"))),
                "inf" => text(format!("{header}\n{}\n", with(last, "inf"))),
                "negative" => text(format!("{header}\n{}\n", with(0, "-1"))),
                "huge number" => text(format!("{header}\n{}\n", with(0, "99999999999999999999"))),
                "duplicate" => text(format!("{header}\n{row}\n{row}\n")),
                "ragged row" => text(format!("{header}\n{row},1\n")),
                "width bomb" => {
                    // 100,000 columns in the header, and a row of a million fields.
                    let cols: Vec<String> = (0..100_000).map(|i| format!("f{i}")).collect();
                    let wide_header = format!("{},{}", header, cols.join(","));
                    if reader.name == "MDP features.csv" {
                        // The header is legal here: the budget of pairs x features is not.
                        let _ = dir;
                        text(format!("{wide_header}\n"))
                    } else {
                        text(format!("{header}\n{row}{}\n", ",0".repeat(1_000_000)))
                    }
                }
                _ => None,
            }
        }
        Valid::Text(line) => match class {
            // Transformed without its final newline (a cut line must be a cut line).
            _ if line.ends_with('\n') => content(
                &Reader {
                    valid: Valid::Text(line.trim_end()),
                    ..*reader
                },
                class,
                dir,
            ),
            "header only" => text(format!("{}\n", &line[..line.len() / 2])),
            "wrong header" => text(format!("x{line}\n")),
            "BOM" => text(format!("\u{feff}{line}\n")),
            "NaN" => text("NaN\n".into()),
            "inf" => text("inf\n".into()),
            "negative" => text(format!("-{line}\n")),
            "huge number" => text(format!("{line}{line}\n")),
            "duplicate" => text(format!("{line}\n{line}\n")),
            "ragged row" => text(format!("{}\n", &line[..line.len() - 1])),
            "width bomb" => text(format!("{}\n", "f".repeat(60_000))),
            _ => None,
        },
        Valid::Bytes(valid) => {
            let valid = std::fs::read(dir.join(valid)).unwrap();
            let mut flipped = valid.clone();
            let at = flipped.len() / 2;
            flipped[at] ^= 0x40;
            match class {
                // An image's header alone; a flash cut short.
                "header only" => Some(Bad::Bytes(valid[..64.min(valid.len())].to_vec())),
                "wrong header" => {
                    let mut v = valid.clone();
                    v[0] ^= 0xff;
                    if reader.name == "flash file" {
                        v.push(0);
                    }
                    Some(Bad::Bytes(v))
                }
                "duplicate" => Some(Bad::Bytes([valid.clone(), valid].concat())),
                "ragged row" if reader.name != "flash file" => Some(Bad::Bytes(flipped)),
                "ragged row" => Some(Bad::Bytes(valid[..valid.len() - 1].to_vec())),
                _ => None,
            }
        }
    }
}

/// Every path under `dir`.
fn tree(dir: &Path) -> BTreeSet<PathBuf> {
    let mut out = BTreeSet::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let e = e.unwrap();
            if e.file_type().unwrap().is_dir() {
                stack.push(e.path());
            }
            out.insert(e.path());
        }
    }
    out
}

/// One run's outcome.
struct Outcome {
    code: Option<i32>,
    stderr: String,
    seconds: f64,
    peak_kib: i64,
}

/// Run `bin` with `args` in `dir` under the address-space limit; measure its time and
/// peak resident memory.
fn run_limited(bin: &Path, args: &[String], dir: &Path) -> Outcome {
    let err_path = dir.join("..").join("stderr.txt");
    let err_file = std::fs::File::create(&err_path).unwrap();
    let mut cmd = Command::new(bin);
    cmd.args(args)
        .current_dir(dir)
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(err_file);
    // SAFETY: `setrlimit` is async-signal-safe and only touches the child's own limits.
    unsafe {
        cmd.pre_exec(|| {
            let limit = libc::rlimit {
                rlim_cur: ADDRESS_SPACE,
                rlim_max: ADDRESS_SPACE,
            };
            if libc::setrlimit(libc::RLIMIT_AS, &limit) != 0 {
                return Err(std::io::Error::last_os_error());
            }
            Ok(())
        });
    }
    let start = Instant::now();
    let child = cmd.spawn().unwrap();
    let pid = child.id() as libc::pid_t;
    let mut status = 0;
    // SAFETY: an all-zero `rusage` is a valid value of that plain C struct.
    let mut usage: libc::rusage = unsafe { std::mem::zeroed() };
    // SAFETY: `pid` is our child, not yet reaped (std's `Child` is never waited on).
    let reaped = unsafe { libc::wait4(pid, &mut status, 0, &mut usage) };
    let seconds = start.elapsed().as_secs_f64();
    assert_eq!(reaped, pid, "wait4 failed");
    drop(child);
    let code = libc::WIFEXITED(status).then(|| libc::WEXITSTATUS(status));
    Outcome {
        code,
        stderr: std::fs::read_to_string(&err_path).unwrap_or_default(),
        seconds,
        peak_kib: usage.ru_maxrss,
    }
}

/// The valid files every reader's command needs besides the bad one.
fn setup(dir: &Path) {
    let w = |name: &str, text: &str| {
        let p = dir.join(name);
        std::fs::create_dir_all(p.parent().unwrap()).unwrap();
        std::fs::write(p, text).unwrap();
    };
    let t = "state,action,next_state,probability\n0,0,0,1\n0,1,1,1\n1,0,1,1\n1,1,0,1\n";
    w("m/transitions.csv", t);
    w("m/start.csv", "state,probability\n0,1\n");
    w("m/features.csv", "state,f0\n0,1\n1,0\n");
    w("r.csv", "state,action,reward\n0,0,1\n");
    // A valid image signed with the example key (whose public key is the firmware's
    // built-in one) and a valid flash file holding it.
    use hwirl_core::image::{EXAMPLE_SECRET_KEY, SigningKey};
    let key = SigningKey::from_bytes(&EXAMPLE_SECRET_KEY);
    let policy = hwirl::policy::TabularPolicy::from_policy(&hwirl_core::style::Style::LM3);
    let input = hwirl::image::ExportInput::policy_only(&policy, "LM3", 1);
    hwirl::image::export_image(&dir.join("ok.hwi"), &input, &key).unwrap();
    let flash = vec![0xffu8; hwirl_fw::layout::FLASH_LEN];
    std::fs::write(dir.join("flash.bin"), flash).unwrap();
}

/// The arguments of `reader`'s command with `file` as its file.
fn args_of(reader: &Reader, file: &str) -> Vec<String> {
    reader
        .args
        .split(' ')
        .map(|a| a.replace("FILE/..", "m").replace("FILE", file))
        .collect()
}

/// Run `reader`'s command on a valid file (the setup's own for the MDP folder's files);
/// the problem, if it is not accepted.
fn valid_run(reader: &Reader, file: &str) -> Option<String> {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("work");
    std::fs::create_dir(&dir).unwrap();
    setup(&dir);
    let path = dir.join(file);
    if !path.exists() {
        let bytes = match reader.valid {
            // The one-row samples of these are not whole files: a policy has every state,
            // a recording at least two steps.
            _ if reader.name == "policy" => {
                let p = dir.join("full-policy.csv");
                hwirl::policy::TabularPolicy::from_policy(&hwirl_core::style::Style::LM3)
                    .write_csv(&p)
                    .unwrap();
                std::fs::read(p).unwrap()
            }
            Valid::Csv(header, row) if reader.name == "recording" => {
                format!("{header}\n{row}\n1,2,9,9,9,2\n").into_bytes()
            }
            Valid::Csv(header, row) => format!("{header}\n{row}\n").into_bytes(),
            Valid::Text(text) => text.as_bytes().to_vec(),
            Valid::Bytes(name) => std::fs::read(dir.join(name)).unwrap(),
        };
        std::fs::write(&path, bytes).unwrap();
        use std::os::unix::fs::PermissionsExt;
        // A secret key must not be readable by others.
        std::fs::set_permissions(&path, std::fs::Permissions::from_mode(0o600)).unwrap();
    }
    let out = run_limited(&bin(reader.bin), &args_of(reader, file), &dir);
    (out.code != Some(0)).then(|| format!("exit {:?}: {}", out.code, out.stderr.trim_end()))
}

/// Put the bad file of `class` at `dir/name`; false when the class does not apply.
fn place(reader: &Reader, class: &str, dir: &Path, path: &Path) -> bool {
    let Some(bad) = content(reader, class, dir) else {
        return false;
    };
    let _ = std::fs::remove_file(path);
    let _ = std::fs::remove_dir_all(path);
    match bad {
        Bad::Bytes(b) => std::fs::write(path, b).unwrap(),
        Bad::Sparse(len) => std::fs::File::create(path).unwrap().set_len(len).unwrap(),
        Bad::Dir => std::fs::create_dir(path).unwrap(),
        Bad::Fifo => {
            let c = std::ffi::CString::new(path.as_os_str().as_encoded_bytes()).unwrap();
            // SAFETY: a valid NUL-terminated path.
            assert_eq!(unsafe { libc::mkfifo(c.as_ptr(), 0o644) }, 0);
        }
        Bad::DevZero => std::os::unix::fs::symlink("/dev/zero", path).unwrap(),
    }
    true
}

#[test]
fn every_reader_refuses_every_bad_input_class_in_one_line_quickly_and_in_bounded_memory() {
    let mut failures = Vec::new();
    // class -> (worst seconds, its case), (worst peak KiB, its case)
    let mut worst: Vec<(&str, f64, String, i64, String)> = Vec::new();
    let mut runs = 0;
    for reader in readers() {
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path().join("work");
        std::fs::create_dir(&dir).unwrap();
        setup(&dir);
        // The MDP folder's own files are bad in place; other readers get `bad.*`.
        let file = match reader.name {
            "MDP transitions.csv" => "m/transitions.csv",
            "MDP start.csv" => "m/start.csv",
            "MDP features.csv" => "m/features.csv",
            "flash file" => "bad.bin",
            _ => "bad.in",
        };
        let path = dir.join(file);
        let original = std::fs::read(&path).ok();
        // The valid file first, in a folder of its own: the command must accept it, or
        // the bad classes below would prove nothing.
        if let Some(problem) = valid_run(&reader, file) {
            failures.push(format!("{} / valid: {problem}", reader.name));
        }
        for &class in classes() {
            if !place(&reader, class, &dir, &path) {
                continue;
            }
            let args = args_of(&reader, file);
            let before = tree(&dir);
            let out = run_limited(&bin(reader.bin), &args, &dir);
            runs += 1;
            let case = format!("{} / {class}", reader.name);
            let after = tree(&dir);
            let line = out.stderr.trim_end();
            let mut problems = Vec::new();
            if out.code != Some(1) {
                problems.push(format!("exit {:?}", out.code));
            }
            if line.lines().count() != 1 {
                problems.push("not one line on stderr".to_owned());
            }
            if before != after {
                problems.push(format!(
                    "files changed: {:?}",
                    after.symmetric_difference(&before).collect::<Vec<_>>()
                ));
            }
            if out.seconds > 5.0 * TIME_LIMIT.as_secs_f64() {
                problems.push(format!("took {:.2} s", out.seconds));
            }
            if out.peak_kib > PEAK_LIMIT_KIB {
                problems.push(format!(
                    "peak memory {} KiB above {PEAK_LIMIT_KIB} KiB",
                    out.peak_kib
                ));
            }
            if !problems.is_empty() {
                failures.push(format!("{case}: {}: {line}", problems.join(", ")));
            }
            println!("{case}: {:.3} s, {} KiB: {line}", out.seconds, out.peak_kib);
            match worst.iter_mut().find(|w| w.0 == class) {
                Some(w) => {
                    if out.seconds > w.1 {
                        (w.1, w.2) = (out.seconds, reader.name.to_owned());
                    }
                    if out.peak_kib > w.3 {
                        (w.3, w.4) = (out.peak_kib, reader.name.to_owned());
                    }
                }
                None => worst.push((
                    class,
                    out.seconds,
                    reader.name.to_owned(),
                    out.peak_kib,
                    reader.name.to_owned(),
                )),
            }
        }
        if let Some(o) = original {
            let _ = std::fs::remove_dir_all(&path);
            let _ = std::fs::remove_file(&path);
            std::fs::write(&path, o).unwrap();
        }
    }
    println!(
        "\n| class | worst time | reader | worst peak memory | reader |\n| --- | ---: | --- | ---: | --- |"
    );
    for (class, s, sr, kib, kr) in &worst {
        println!(
            "| {class} | {:.0} ms | {sr} | {:.1} MiB | {kr} |",
            s * 1e3,
            *kib as f64 / 1024.0
        );
    }
    println!("{runs} bad runs");
    assert!(
        failures.is_empty(),
        "{} of {runs} runs failed:\n{}",
        failures.len(),
        failures.join("\n")
    );
    assert_eq!(
        runs, BAD_RUNS,
        "the matrix has {runs} bad runs: update BAD_RUNS and README's count"
    );
}

/// `hwirl drive` of the largest length without `--csv` is summarised as it runs: its
/// peak memory stays far below what keeping its trajectory would take (a `Step` per
/// step, 5,000,000 of them), whatever the build.
#[test]
fn a_drive_of_the_largest_length_holds_no_trajectory() {
    let tmp = tempfile::tempdir().unwrap();
    let steps = 5_000_000u64;
    let trajectory_kib = steps * std::mem::size_of::<hwirl::demo::Step>() as u64 / 1024;
    let args: Vec<String> = ["drive", "--style", "LM3", "--steps", "5000000", "--json"]
        .map(String::from)
        .to_vec();
    let out = run_limited(&bin("hwirl"), &args, tmp.path());
    println!(
        "hwirl drive --steps {steps}: {:.2} s, peak {} KiB (a kept trajectory: {trajectory_kib} KiB)",
        out.seconds, out.peak_kib
    );
    assert_eq!(out.code, Some(0), "{}", out.stderr);
    assert!(
        (out.peak_kib as u64) < trajectory_kib / 2,
        "peak {} KiB: the drive kept its trajectory ({trajectory_kib} KiB)?",
        out.peak_kib
    );
}
