//! Hardening of the `gonio` binary (issue 10): no panic, hang or unbounded read on any input;
//! closed pipes, streams without end, links, devices and read-only files as inputs and outputs;
//! strict CSV; negative and out-of-range flags named; outputs checked before the work; short
//! quotations of bad input. The test of the measured file is ignored without ../shared/data
//! (see build.rs), the FIFO one where there is no mkfifo.

use gonio_brdf::testdata::shared_path;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

/// How long a run that must stop at once may take before it counts as a hang (generous: the
/// machine is shared; the runs take milliseconds).
const HANG: Duration = Duration::from_secs(20);

/// SIGPIPE's number (13 on every Unix gonio runs on).
#[cfg(unix)]
const SIGPIPE: i32 = 13;

fn spawn(args: &[&str], stdin: Stdio) -> Child {
    Command::new(env!("CARGO_BIN_EXE_gonio"))
        .args(args)
        .stdin(stdin)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

fn gonio(args: &[&str], stdin: Option<&str>) -> Output {
    let mut child = spawn(args, Stdio::piped());
    let mut pipe = child.stdin.take().unwrap();
    if let Some(s) = stdin {
        // A run that fails before reading its input closes the pipe: not an error here.
        let _ = pipe.write_all(s.as_bytes());
    }
    drop(pipe);
    child.wait_with_output().unwrap()
}

/// Wait for `child`, killing it and failing the test after [`HANG`].
fn wait_bounded(mut child: Child, what: &str) -> Output {
    let t = Instant::now();
    while child.try_wait().unwrap().is_none() {
        if t.elapsed() > HANG {
            let _ = child.kill();
            let _ = child.wait();
            panic!("{what}: still running after {HANG:?}");
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    child.wait_with_output().unwrap()
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("gonio-hardening-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    let p = d.join(name);
    let _ = std::fs::remove_file(&p);
    p
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// A generated table to read.
fn table(name: &str, args: &[&str]) -> PathBuf {
    let p = tmp(name);
    let mut a = vec!["generate"];
    a.extend(args);
    a.extend(["-o", s(&p)]);
    let o = gonio(&a, None);
    assert!(o.status.success(), "{a:?}: {}", stderr(&o));
    p
}

fn fails_with(o: &Output, needles: &[&str], what: &str) {
    let e = stderr(o);
    assert!(!o.status.success(), "{what}: succeeded; stderr: {e}");
    assert!(!e.contains("panicked"), "{what}: {e}");
    for n in needles {
        assert!(e.contains(n), "{what}: {n:?} not in: {e}");
    }
}

#[test]
fn closed_stdout_ends_every_printing_command_quietly() {
    let t = table("pipe-phong.gonio", &["phong"]);
    let mut rows = String::new();
    for _ in 0..20_000 {
        rows.push_str("0.3,0.1,0.9,-0.2,0.1,0.9\n");
    }
    let runs: [(&[&str], Option<&str>); 4] = [
        (&["inspect", s(&t)], None),
        (&["bench", "paper", "--quick"], None),
        (&["eval", s(&t)], Some(&rows)),
        (&["sample", s(&t), "--wi", "0,0,1", "-n", "100000"], None),
    ];
    for (args, input) in runs {
        let mut child = spawn(args, Stdio::piped());
        // The reader goes away before the first line is printed.
        drop(child.stdout.take());
        let mut pipe = child.stdin.take().unwrap();
        if let Some(i) = input {
            // The child may already have died of the closed pipe.
            let _ = pipe.write_all(i.as_bytes());
        }
        drop(pipe);
        let o = wait_bounded(child, &format!("{args:?}"));
        let e = stderr(&o);
        assert!(
            !e.contains("panicked") && !e.contains("Broken pipe") && !e.contains("error"),
            "{args:?}: {e}"
        );
        #[cfg(unix)]
        {
            use std::os::unix::process::ExitStatusExt;
            assert!(
                o.status.success() || o.status.signal() == Some(SIGPIPE),
                "{args:?}: {:?}",
                o.status
            );
        }
        assert_ne!(o.status.code(), Some(101), "{args:?}");
    }
}

#[cfg(unix)]
#[test]
fn endless_inputs_are_refused_at_once() {
    let t = table("zero-lambert.gonio", &["lambert"]);
    let zero = || Stdio::from(std::fs::File::open("/dev/zero").unwrap());
    let runs: [(&[&str], Stdio, &[&str]); 5] = [
        (
            &["inspect", "/dev/zero"],
            Stdio::null(),
            &["/dev/zero", "unknown file format"],
        ),
        (
            &["eval", s(&t), "-i", "/dev/zero"],
            Stdio::null(),
            &["/dev/zero:1", "longer than"],
        ),
        (&["eval", s(&t)], zero(), &["<stdin>:1", "longer than"]),
        (
            &["sample", "/dev/zero", "--wi", "0,0,1"],
            Stdio::null(),
            &["unknown file format"],
        ),
        (
            &["bench", "measured", "--file", s(&t), "--pairs", "/dev/zero"],
            Stdio::null(),
            &["/dev/zero:1"],
        ),
    ];
    for (args, stdin, needles) in runs {
        let o = wait_bounded(spawn(args, stdin), &format!("{args:?}"));
        fails_with(&o, needles, &format!("{args:?}"));
        // Only a short, escaped excerpt of the NUL bytes is quoted back.
        assert!(stderr(&o).len() < 400, "{args:?}: {}", stderr(&o));
    }
}

/// A FIFO that a writer keeps filling with zeros: refused after its first bytes. Every Unix
/// has mkfifo (POSIX), so there its absence fails the test.
#[test]
#[cfg_attr(not(unix), ignore = "FIFOs and mkfifo need a Unix system")]
fn an_endless_fifo_is_refused_at_once() {
    let fifo = tmp("zeros.fifo");
    match Command::new("mkfifo").arg(&fifo).status() {
        Ok(st) => assert!(st.success(), "mkfifo {}: {st}", fifo.display()),
        Err(e) => panic!("mkfifo is not available: {e}"),
    }
    let path = fifo.clone();
    let writer = std::thread::spawn(move || {
        let mut f = std::fs::OpenOptions::new().write(true).open(&path).unwrap();
        let block = [0u8; 65536];
        // Ends when gonio closes its end (the write fails: this process ignores SIGPIPE).
        while f.write_all(&block).is_ok() {}
    });
    let o = wait_bounded(spawn(&["inspect", s(&fifo)], Stdio::null()), "inspect FIFO");
    fails_with(&o, &["zeros.fifo", "unknown file format"], "inspect FIFO");
    writer.join().unwrap();
}

#[cfg(unix)]
#[test]
fn outputs_write_through_links_into_devices_and_never_over_read_only_files() {
    use std::os::unix::fs::symlink;
    // A link given as -o: the file it points to is replaced, the link kept.
    let target = tmp("link-target.gonio");
    std::fs::write(&target, "old").unwrap();
    let link = tmp("link.gonio");
    symlink(&target, &link).unwrap();
    let o = gonio(&["generate", "lambert", "-o", s(&link)], None);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(std::fs::symlink_metadata(&link)
        .unwrap()
        .file_type()
        .is_symlink());
    let o = gonio(&["inspect", s(&target), "--no-albedo"], None);
    assert!(o.status.success(), "{}", stderr(&o));
    // Devices are written in place: /dev/null takes the output, /dev/stdout passes it on.
    let t = table("dev-lambert.gonio", &["lambert"]);
    let o = gonio(&["eval", s(&t), "-o", "/dev/null"], Some("0,0,1,0,0,1\n"));
    assert!(o.status.success(), "{}", stderr(&o));
    use std::os::unix::fs::FileTypeExt;
    assert!(std::fs::metadata("/dev/null")
        .unwrap()
        .file_type()
        .is_char_device());
    let o = gonio(
        &[
            "sample",
            s(&t),
            "--wi",
            "0,0,1",
            "-n",
            "3",
            "-o",
            "/dev/stdout",
        ],
        None,
    );
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(String::from_utf8_lossy(&o.stdout).lines().count(), 4);
    // /dev/stdout redirected to a file (`>>` here): written where it points, appending.
    let log = tmp("stdout-log.csv");
    std::fs::write(&log, "before\n").unwrap();
    let appending = std::fs::OpenOptions::new().append(true).open(&log).unwrap();
    let st = Command::new(env!("CARGO_BIN_EXE_gonio"))
        .args([
            "sample",
            s(&t),
            "--wi",
            "0,0,1",
            "-n",
            "2",
            "-o",
            "/dev/stdout",
        ])
        .stdout(appending)
        .status()
        .unwrap();
    assert!(st.success());
    let text = std::fs::read_to_string(&log).unwrap();
    assert!(
        text.starts_with("before\nwo_x,") && text.lines().count() == 4,
        "{text}"
    );
    // A read-only file is not replaced; the error names it.
    let ro = tmp("read-only.gonio");
    std::fs::write(&ro, "keep").unwrap();
    let mut p = std::fs::metadata(&ro).unwrap().permissions();
    p.set_readonly(true);
    std::fs::set_permissions(&ro, p).unwrap();
    let o = gonio(&["generate", "lambert", "-o", s(&ro)], None);
    fails_with(&o, &["read-only.gonio", "read-only"], "read-only output");
    assert_eq!(std::fs::read_to_string(&ro).unwrap(), "keep");
    // A directory is no output.
    let dir = std::env::temp_dir();
    let o = gonio(&["eval", s(&t), "-o", s(&dir)], Some("0,0,1,0,0,1\n"));
    fails_with(&o, &["directory"], "directory output");
}

/// The values of an `eval` output after its header.
fn values(o: &Output) -> Vec<f64> {
    String::from_utf8_lossy(&o.stdout)
        .lines()
        .skip(1)
        .map(|l| l.split(',').next().unwrap().parse().unwrap())
        .collect()
}

#[test]
fn eval_csv_takes_only_its_header_and_counts_rows_that_evaluate_to_zero() {
    let t = table("csv-phong.gonio", &["phong"]);
    let row = "0.5,0,0.5,-0.5,0,0.5";
    // A first line that is not the header nor numbers is an error naming the line.
    for (input, needle) in [
        (format!("wi\n{row}\n"), "<stdin>:1: 'wi' is not a number"),
        (
            format!("wi_x;wi_y;wi_z;wo_x;wo_y;wo_z\n{row}\n"),
            "the only header line accepted is wi_x,wi_y,wi_z,wo_x,wo_y,wo_z",
        ),
        (
            format!("{row}\nwi_x,wi_y,wi_z,wo_x,wo_y,wo_z\n"),
            "<stdin>:2:",
        ),
    ] {
        let o = gonio(&["eval", s(&t)], Some(&input));
        fails_with(&o, &[needle], &input);
    }
    // The header, with or without a BOM; a BOM before a numeric first row keeps the row.
    let one = values(&gonio(&["eval", s(&t)], Some(&format!("{row}\n"))));
    assert_eq!(one.len(), 1);
    assert!(one[0] > 0.0);
    for input in [
        format!("wi_x,wi_y,wi_z,wo_x,wo_y,wo_z\n{row}\n"),
        format!("\u{feff}wi_x, wi_y, wi_z, wo_x, wo_y, wo_z\r\n{row}\r\n"),
        format!("\u{feff}{row}\n"),
    ] {
        let o = gonio(&["eval", s(&t)], Some(&input));
        assert!(o.status.success(), "{input:?}: {}", stderr(&o));
        assert_eq!(values(&o), one, "{input:?}");
    }
    // Zero-length and below-horizon directions: rows kept (0), counted in one line.
    let input = format!("{row}\n0,0,0,0,0,1\n0,0,1,0,0,-1\n0.5,0,0.5,1,0,0\n{row}\n");
    for simd in ["reference", "auto"] {
        let o = gonio(&["eval", s(&t), "--simd", simd], Some(&input));
        assert!(o.status.success(), "{}", stderr(&o));
        assert_eq!(values(&o), [one[0], 0.0, 0.0, 0.0, one[0]], "{simd}");
        let e = stderr(&o);
        assert_eq!(e.lines().count(), 1, "{e}");
        assert!(
            e.contains("3 of 5 direction pairs evaluate to 0")
                && e.contains("1 with a zero-length direction")
                && e.contains("2 with a direction at or below the horizon"),
            "{e}"
        );
    }
    // Any finite length is a direction: 1e300 and 1e-320 give the unit vector's value.
    let input = "5e299,0,5e299,-5e299,0,5e299\n5e-321,0,5e-321,-5e-321,0,5e-321\n5e38,0,5e38,-5e38,0,5e38\n";
    for simd in ["reference", "auto"] {
        let o = gonio(&["eval", s(&t), "--simd", simd], Some(input));
        assert!(o.status.success(), "{}", stderr(&o));
        for v in values(&o) {
            assert!(
                (v - one[0]).abs() <= 1e-5 * one[0],
                "{simd}: {v} vs {}",
                one[0]
            );
        }
    }
    let o = gonio(&["sample", s(&t), "--wi", "1e300,0,1e300", "-n", "4"], None);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = String::from_utf8_lossy(&o.stdout).into_owned();
    assert!(
        text.lines().skip(1).all(|l| !l.starts_with("0,0,0,0")),
        "{text}"
    );
    // bench measured --pairs reads the same way, and refuses before any work.
    let bad = tmp("bad-pairs.csv");
    std::fs::write(&bad, format!("wi\n{row}\n")).unwrap();
    let o = gonio(
        &["bench", "measured", "--file", s(&t), "--pairs", s(&bad)],
        None,
    );
    fails_with(
        &o,
        &["bad-pairs.csv:1", "'wi' is not a number"],
        "bench pairs",
    );
    assert!(o.stdout.is_empty());
}

#[test]
fn negative_and_out_of_range_flags_are_named() {
    let t = table("flags-lambert.gonio", &["lambert"]);
    let out = tmp("flags-out.gonio");
    let o_ = s(&out);
    let cases: Vec<(Vec<&str>, &[&str])> = vec![
        (
            vec!["convert", s(&t), o_, "--resample", "--max-error", "-1"],
            &["--max-error -1", "(0, 1]"],
        ),
        (
            vec![
                "convert",
                s(&t),
                o_,
                "--resample",
                "--max-albedo-error",
                "-0.5",
            ],
            &["--max-albedo-error -0.5"],
        ),
        (
            vec!["convert", s(&t), o_, "--resample", "--max-knots", "-5,3,3"],
            &["--max-knots '-5,3,3'"],
        ),
        (
            vec!["convert", s(&t), o_, "--resample", "--max-knots", "3,96,64"],
            &["--max-knots '3,96,64'", "4..=4096"],
        ),
        (
            vec!["generate", "phong", "--kd", "-0.5", "-o", o_],
            &["--kd '-0.5'", "[0, 1]"],
        ),
        (
            vec!["generate", "phong", "--ks", "-0.1,0.2,0.3", "-o", o_],
            &["--ks"],
        ),
        (
            vec!["generate", "lambert", "--rho", "1.5", "-o", o_],
            &["--rho '1.5'"],
        ),
        (
            vec!["generate", "phong", "-n", "-5", "-o", o_],
            &["--exponent (-n) -5"],
        ),
        (
            vec!["generate", "ggx-aniso", "--alpha-x", "-0.1", "-o", o_],
            &["--alpha-x -0.1"],
        ),
        (
            vec!["generate", "lambert", "--sigma", "-3", "-o", o_],
            &["'-3'", "--sigma"],
        ),
        (
            vec!["generate", "lambert", "--theta", "1", "-o", o_],
            &["--theta 1"],
        ),
        (
            vec!["generate", "lambert", "--sigma-max", "-10", "-o", o_],
            &["--sigma-max -10"],
        ),
        (
            vec!["generate", "lambert", "--theta-max", "200", "-o", o_],
            &["--theta-max 200"],
        ),
        (
            vec!["generate", "lambert", "--theta-power", "9", "-o", o_],
            &["--theta-power 9"],
        ),
        (
            vec!["sample", s(&t), "--wi", "0,0,1", "--seed", "-1"],
            &["'-1'", "--seed"],
        ),
        (
            vec!["sample", s(&t), "--wi", "0,0,1", "-n", "-1"],
            &["'-1'", "-n"],
        ),
        (
            vec!["sample", s(&t), "--wi", "-1,0,-1"],
            &["--wi '-1,0,-1'", "above the surface"],
        ),
        (vec!["bench", "sampling", "--n", "-1"], &["'-1'", "--n"]),
        (vec!["bench", "sampling", "--n", "8"], &["--n 8"]),
    ];
    for (args, needles) in cases {
        let o = gonio(&args, None);
        fails_with(&o, needles, &format!("{args:?}"));
        assert!(!stderr(&o).contains("unexpected argument"), "{args:?}");
        assert!(!out.exists(), "{args:?} wrote {}", out.display());
    }
}

#[test]
fn outputs_are_checked_before_the_work() {
    let t = table("early-lambert.gonio", &["lambert"]);
    let missing = tmp("no-such-dir").join("out");
    let m = |ext: &str| missing.with_extension(ext).to_str().unwrap().to_string();
    let (json, gonio_out, csv, png) = (m("json"), m("gonio"), m("csv"), m("png"));
    let runs: Vec<Vec<&str>> = vec![
        vec!["bench", "paper", "--json", &json],
        vec!["bench", "sampling", "--json", &json],
        vec!["bench", "figure2", "-o", &png],
        vec!["bench", "trace", "--dump-mesh", &csv],
        vec!["convert", s(&t), &gonio_out],
        vec!["convert", s(&t), &gonio_out, "--resample"],
        vec!["generate", "ggx-aniso", "-o", &gonio_out],
        vec!["sample", s(&t), "--wi", "0,0,1", "-o", &csv],
        vec!["eval", s(&t), "-o", &csv],
    ];
    for args in runs {
        let t0 = Instant::now();
        let o = wait_bounded(spawn(&args, Stdio::null()), &format!("{args:?}"));
        fails_with(&o, &["no-such-dir", "does not exist"], &format!("{args:?}"));
        // Refused before the work: nothing measured, printed or resampled.
        assert!(o.stdout.is_empty(), "{args:?}");
        assert!(t0.elapsed() < Duration::from_secs(10), "{args:?}");
    }
}

#[test]
fn generate_and_convert_agree_on_output_formats_and_merl_is_known_by_content() {
    let t = table("fmt-blinn.gonio", &["blinn"]);
    // An extension that names no format: refused by both, unless --to names one.
    let txt = tmp("fmt.txt");
    let o = gonio(&["generate", "lambert", "-o", s(&txt)], None);
    fails_with(&o, &["fmt.txt", "--to"], "generate .txt");
    assert!(!txt.exists());
    let o = gonio(&["convert", s(&t), s(&txt)], None);
    fails_with(&o, &["fmt.txt", "--to"], "convert .txt");
    let o = gonio(
        &["generate", "lambert", "--to", "native", "-o", s(&txt)],
        None,
    );
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(gonio(&["inspect", s(&txt), "--no-albedo"], None)
        .status
        .success());
    // --to against the extension: refused.
    let g = tmp("fmt-out.gonio");
    let o = gonio(&["convert", s(&t), s(&g), "--to", "merl"], None);
    fails_with(
        &o,
        &["fmt-out.gonio", "gonio native", "MERL"],
        "convert --to merl .gonio",
    );
    let o = gonio(&["generate", "lambert", "--to", "zemax", "-o", s(&g)], None);
    fails_with(&o, &["fmt-out.gonio"], "generate --to zemax .gonio");
    assert!(!g.exists());
    // RGB into Zemax text: refused before the table is made.
    let z = tmp("fmt-rgb.bsdf");
    let o = gonio(
        &["generate", "phong", "--kd", "0.1,0.2,0.3", "-o", s(&z)],
        None,
    );
    fails_with(&o, &["fmt-rgb.bsdf", "monochrome"], "generate rgb .bsdf");
    // MERL data under another name: recognised by content.
    let dat = tmp("fmt-merl.dat");
    let o = gonio(&["convert", s(&t), s(&dat), "--to", "merl"], None);
    assert!(o.status.success(), "{}", stderr(&o));
    let bytes = std::fs::read(&dat).unwrap();
    assert_eq!(
        gonio_brdf::Format::sniff(&bytes),
        Some(gonio_brdf::Format::Merl)
    );
    // The same bytes cut short, under a name without the extension: the hint says why.
    let cut = tmp("fmt-cut.dat");
    std::fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap();
    let o = gonio(&["inspect", s(&cut)], None);
    fails_with(&o, &["fmt-cut.dat", "MERL dimensions"], "cut MERL");
}

#[test]
fn zemax_text_is_detected_whatever_falls_on_the_sniffed_head() {
    // A Zemax file whose comment puts a two-byte character across byte 4096.
    let z = table("sniff.bsdf", &["lambert", "--paper-grid"]);
    let body = std::fs::read_to_string(&z).unwrap();
    let mut text = String::from("# ");
    text.push_str(&"x".repeat(4093));
    text.push_str("é\n");
    assert_eq!(text.as_bytes()[4095], 0xc3);
    text.push_str(&body);
    let p = tmp("sniff-straddle.bsdf");
    std::fs::write(&p, &text).unwrap();
    let o = gonio(&["inspect", s(&p), "--no-albedo"], None);
    assert!(o.status.success(), "{}", stderr(&o));
    // With a BOM, CR-only lines and a Latin-1 comment, the file is Zemax text; whether the
    // reader takes it is the reader's business, but it is no "unknown file format".
    let mut latin1 = b"# Gr\xfc\xdfe 20\xb0\n".to_vec();
    latin1.extend_from_slice(body.as_bytes());
    for (name, bytes) in [
        ("sniff-bom.bsdf", format!("\u{feff}{body}").into_bytes()),
        ("sniff-cr.bsdf", body.replace('\n', "\r").into_bytes()),
        ("sniff-latin1.bsdf", latin1),
    ] {
        let p = tmp(name);
        std::fs::write(&p, bytes).unwrap();
        let o = gonio(&["inspect", s(&p), "--no-albedo"], None);
        assert!(
            !stderr(&o).contains("unknown file format"),
            "{name}: {}",
            stderr(&o)
        );
    }
}

#[test]
fn errors_quote_input_briefly_and_escaped() {
    let t = table("quote-lambert.gonio", &["lambert"]);
    let never = tmp("quote-never.gonio");
    let never = s(&never);
    let nul = "\0".repeat(4000);
    let long = "x".repeat(4000);
    let runs: Vec<(Vec<&str>, Option<String>)> = vec![
        (vec!["eval", s(&t)], Some(format!("0,0,1,0,0,{nul}\n"))),
        (vec!["eval", s(&t)], Some(format!("{long}\n"))),
        (
            vec!["generate", "lambert", "--rho", &long, "-o", never],
            None,
        ),
        (vec!["sample", s(&t), "--wi", &long], None),
        (vec!["eval", s(&t), "--simd", &long], Some(String::new())),
        (
            vec!["convert", s(&t), never, "--resample", "--max-knots", &long],
            None,
        ),
    ];
    for (args, input) in runs {
        let o = gonio(&args, input.as_deref());
        let e = stderr(&o);
        assert!(!o.status.success(), "{}", &args[0]);
        assert!(
            e.len() < 400,
            "{} bytes: {}",
            e.len(),
            &e[..400.min(e.len())]
        );
        assert!(!e.contains('\0'), "raw NUL quoted");
        assert!(e.contains("…") && e.contains("(4000 bytes)"), "{e}");
    }
    // A file of NUL bytes after a Zemax-like line: binary, not echoed as a token.
    let p = tmp("nul.bsdf");
    std::fs::write(&p, format!("Source Measured\n{nul}")).unwrap();
    let o = gonio(&["inspect", s(&p)], None);
    fails_with(&o, &["nul.bsdf", "unknown file format"], "NUL file");
    assert!(stderr(&o).len() < 400);
}

#[test]
#[cfg_attr(not(gonio_shared_data), ignore = "needs ../shared/data")]
fn bench_table_is_made_when_absent_and_refused_when_it_does_not_match() {
    let rgl = shared_path("rgl/paper_white_rgb.bsdf");
    let pairs = tmp("bench-pairs.csv");
    std::fs::write(
        &pairs,
        "wi_x,wi_y,wi_z,wo_x,wo_y,wo_z\n0.3,0.1,0.9,-0.2,0.1,0.9\n0.1,0,1,0.2,0.3,0.8\n",
    )
    .unwrap();
    let made = tmp("bench-made.gonio");
    let run = |table: &Path| {
        gonio(
            &[
                "bench",
                "measured",
                "--quick",
                "--file",
                s(&rgl),
                "--table",
                s(table),
                "--pairs",
                s(&pairs),
            ],
            None,
        )
    };
    // Absent: resampled and written there; then read back and used.
    let o = run(&made);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stderr(&o).contains("into"), "{}", stderr(&o));
    let out = String::from_utf8_lossy(&o.stdout).into_owned();
    assert!(out.contains("2 direction pairs from"), "{out}");
    assert!(!out.contains("pairs direction pairs"), "{out}");
    assert!(made.exists());
    let o = run(&made);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(!stderr(&o).contains("resampling"), "{}", stderr(&o));
    assert!(String::from_utf8_lossy(&o.stdout).contains("resampled table, packet kernel"));
    // A file that is itself a table is timed as it is, and not called resampled.
    let o = gonio(
        &[
            "bench",
            "measured",
            "--quick",
            "--file",
            s(&made),
            "--pairs",
            s(&pairs),
        ],
        None,
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let out = String::from_utf8_lossy(&o.stdout).into_owned();
    assert!(
        out.contains("  table, packet kernel") && !out.contains("resampled"),
        "{out}"
    );
    // Tables of something else: refused, naming both files.
    let mono = table("bench-mono.gonio", &["lambert"]);
    let o = run(&mono);
    fails_with(
        &o,
        &["--table", "bench-mono.gonio", "1 channel"],
        "mono table",
    );
    let aniso = table(
        "bench-aniso.gonio",
        &["ggx-aniso", "--kd", "0.3,0.3,0.3", "--f0", "0.5"],
    );
    let o = run(&aniso);
    fails_with(&o, &["bench-aniso.gonio", "anisotropic"], "aniso table");
    let other = table(
        "bench-other.gonio",
        &["phong", "--kd", "0.9,0.05,0.05", "--ks", "0.05"],
    );
    let o = run(&other);
    fails_with(
        &o,
        &["bench-other.gonio", "relative L2 error"],
        "other material",
    );
    // A new table must be a .gonio.
    let o = run(&tmp("bench-made.bsdf"));
    fails_with(&o, &["bench-made.bsdf", ".gonio"], "table as .bsdf");
}

#[test]
fn bench_table_needs_a_file() {
    let o = gonio(
        &["bench", "sampling", "--table", s(&tmp("bench-lone.gonio"))],
        None,
    );
    fails_with(&o, &["--table needs --file"], "table without file");
}

#[test]
fn oversized_grids_are_refused_before_the_table_is_filled() {
    let out = tmp("huge.gonio");
    let args = [
        "generate",
        "lambert",
        "--sigma",
        "16384",
        "--phi",
        "16384",
        "--theta",
        "16384",
        "--theta-power",
        "1",
        "-o",
        s(&out),
    ];
    let o = wait_bounded(spawn(&args, Stdio::null()), "huge grid");
    fails_with(&o, &["--sigma", "more than the table limit"], "huge grid");
    assert!(!out.exists());
}
