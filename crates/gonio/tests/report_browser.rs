//! The HTML report in a real browser (issue 15): headless Chromium driven over the W3C
//! WebDriver protocol by ChromeDriver (a few HTTP requests, written here by hand). The page
//! loads without console errors, dragging the incidence redraws the heat map and the polar
//! plot, and the probe's values equal `gonio eval` at the directions the page used. Ignored,
//! with the reason, where /usr/bin/chromium and /usr/bin/chromedriver are missing (build.rs);
//! `.ci/run` installs them.

use serde_json::{json, Value};
use std::io::{Read, Write};
use std::net::TcpStream;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

/// How long ChromeDriver may take to start, and one request to answer.
const PATIENCE: Duration = Duration::from_secs(60);

mod common;

/// Run gonio, which must succeed.
fn gonio(args: &[&str], stdin: Option<&str>) -> Output {
    let o = common::gonio(args, stdin);
    assert!(o.status.success(), "gonio {args:?}: {}", common::stderr(&o));
    o
}

fn tmp(name: &str) -> PathBuf {
    common::tmp_in("browser", name)
}

/// ChromeDriver on a free port, stopped when dropped.
struct Driver {
    child: Child,
    port: u16,
}

impl Drop for Driver {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

impl Driver {
    fn start() -> Driver {
        let port = std::net::TcpListener::bind("127.0.0.1:0")
            .unwrap()
            .local_addr()
            .unwrap()
            .port();
        let child = Command::new("/usr/bin/chromedriver")
            .arg(format!("--port={port}"))
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .unwrap();
        let d = Driver { child, port };
        let t = Instant::now();
        while d.try_request("GET", "/status", None).is_err() {
            assert!(t.elapsed() < PATIENCE, "chromedriver did not start");
            std::thread::sleep(Duration::from_millis(100));
        }
        d
    }

    /// One HTTP/1.1 request; the response body as JSON.
    fn try_request(
        &self,
        method: &str,
        path: &str,
        body: Option<&Value>,
    ) -> std::io::Result<Value> {
        let mut s = TcpStream::connect(("127.0.0.1", self.port))?;
        s.set_read_timeout(Some(PATIENCE))?;
        let body = body.map(|b| b.to_string()).unwrap_or_default();
        write!(
            s,
            "{method} {path} HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-Type: application/json\r\nContent-Length: {}\r\n\r\n{body}",
            body.len()
        )?;
        // ChromeDriver keeps the connection open whatever the request says: read the header,
        // then as many bytes as it announces (or chunks up to the last one).
        let mut raw = Vec::new();
        let mut buf = [0u8; 65536];
        let split = loop {
            if let Some(i) = raw.windows(4).position(|w| w == b"\r\n\r\n") {
                break i + 4;
            }
            let n = s.read(&mut buf)?;
            if n == 0 {
                return Err(std::io::Error::other("connection closed in the header"));
            }
            raw.extend_from_slice(&buf[..n]);
        };
        let head = String::from_utf8_lossy(&raw[..split]).to_ascii_lowercase();
        let length = head.lines().find_map(|l| {
            l.strip_prefix("content-length:")
                .and_then(|v| v.trim().parse::<usize>().ok())
        });
        let done = |raw: &[u8]| match length {
            Some(n) => raw.len() >= split + n,
            None => raw.ends_with(b"0\r\n\r\n"),
        };
        while !done(&raw) {
            let n = s.read(&mut buf)?;
            if n == 0 {
                break;
            }
            raw.extend_from_slice(&buf[..n]);
        }
        let rest = String::from_utf8_lossy(&raw[split..]).into_owned();
        let body = if length.is_none() && head.contains("transfer-encoding: chunked") {
            dechunk(&rest)
        } else {
            rest
        };
        serde_json::from_str(&body).map_err(std::io::Error::other)
    }

    fn request(&self, method: &str, path: &str, body: Option<Value>) -> Value {
        let v = self.try_request(method, path, body.as_ref()).unwrap();
        assert!(
            v["value"].get("error").is_none(),
            "{method} {path}: {}",
            v["value"]
        );
        v["value"].clone()
    }
}

/// The body of a chunked HTTP response.
fn dechunk(mut s: &str) -> String {
    let mut out = String::new();
    while let Some((size, rest)) = s.split_once("\r\n") {
        let n = usize::from_str_radix(size.trim(), 16).unwrap_or(0);
        if n == 0 {
            break;
        }
        out.push_str(&rest[..n]);
        s = rest[n..].trim_start_matches("\r\n");
    }
    out
}

/// A headless Chromium session, ended when dropped.
struct Session<'a> {
    driver: &'a Driver,
    id: String,
}

impl Drop for Session<'_> {
    fn drop(&mut self) {
        let _ = self
            .driver
            .try_request("DELETE", &format!("/session/{}", self.id), None);
    }
}

impl<'a> Session<'a> {
    fn new(driver: &'a Driver, profile: &Path) -> Self {
        // The flags keep Chromium off the network it cannot reach (its background services
        // would otherwise retry, and log, on every start).
        let args = [
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--disable-quic",
            "--no-first-run",
            "--disable-background-networking",
            "--disable-component-update",
            "--disable-sync",
            "--allow-file-access-from-files",
        ];
        let mut args: Vec<String> = args.iter().map(|s| s.to_string()).collect();
        args.push(format!("--user-data-dir={}", profile.display()));
        let caps = json!({"capabilities": {"alwaysMatch": {
            "browserName": "chrome",
            "goog:chromeOptions": {"binary": "/usr/bin/chromium", "args": args},
            "goog:loggingPrefs": {"browser": "ALL"},
        }}});
        let v = driver.request("POST", "/session", Some(caps));
        let id = v["sessionId"].as_str().unwrap().to_string();
        Session { driver, id }
    }

    fn post(&self, what: &str, body: Value) -> Value {
        self.driver
            .request("POST", &format!("/session/{}/{what}", self.id), Some(body))
    }

    fn run(&self, script: &str) -> Value {
        self.post("execute/sync", json!({"script": script, "args": []}))
    }
}

/// The f32 a printed number names.
fn f32_of(s: &str) -> f32 {
    s.trim().parse::<f32>().unwrap()
}

/// Open the report of `file` and check it as the module comment says.
fn check_report(driver: &Driver, file: &Path, evaluated: &Path) {
    let name = file.file_name().unwrap().to_str().unwrap();
    let html = tmp(&format!("{name}.html"));
    gonio(
        &[
            "report",
            file.to_str().unwrap(),
            "-o",
            html.to_str().unwrap(),
        ],
        None,
    );
    let profile = tmp(&format!("profile-{name}"));
    let s = Session::new(driver, &profile);
    s.post("url", json!({"url": format!("file://{}", html.display())}));
    let title = s.run("return document.title;");
    assert!(title.as_str().unwrap().contains(name), "{title}");
    // The view: a picture of the heat map and the polar plot's largest value, before and
    // after the incidence slider moves (set as a drag sets it, then its input event).
    let state = "return [document.getElementById('heat').toDataURL(), document.getElementById('polar').dataset.max, document.getElementById('theta-i-label').textContent];";
    let before = s.run(state);
    s.run("const e = document.getElementById('theta-i'); e.value = '62.5'; e.dispatchEvent(new Event('input'));");
    let after = s.run(state);
    assert_eq!(after[2], "62.5°");
    assert_ne!(before[0], after[0], "the heat map did not change");
    assert_ne!(before[1], after[1], "the polar plot did not change");
    assert!(after[0].as_str().unwrap().len() > 5000, "an empty heat map");
    // The probe at a few outgoing directions, against `gonio eval` of the same vectors.
    for (t, p, phi_i) in [
        ("40", "200", "0"),
        ("10.5", "33", "75"),
        ("85", "359", "190"),
    ] {
        let v = s.run(&format!(
            "document.getElementById('phi-i').value = '{phi_i}'; document.getElementById('phi-i').dispatchEvent(new Event('input'));
             document.getElementById('theta-o').value = '{t}'; document.getElementById('phi-o').value = '{p}';
             document.getElementById('theta-o').dispatchEvent(new Event('input'));
             const d = document.getElementById('probe-value').dataset; return [d.wi, d.wo, d.values];"
        ));
        let row = format!("{},{}\n", v[0].as_str().unwrap(), v[1].as_str().unwrap());
        let o = gonio(&["eval", evaluated.to_str().unwrap()], Some(&row));
        let out = String::from_utf8_lossy(&o.stdout);
        let want: Vec<f32> = out.lines().nth(1).unwrap().split(',').map(f32_of).collect();
        let got: Vec<f32> = v[2].as_str().unwrap().split(',').map(f32_of).collect();
        assert_eq!(got, want, "{name}: probe at {row}");
        assert!(
            want.iter().any(|&x| x > 0.0),
            "{name}: a zero probe proves little"
        );
    }
    // No error reached the console.
    let logs = s.post("se/log", json!({"type": "browser"}));
    let bad: Vec<&Value> = logs
        .as_array()
        .unwrap()
        .iter()
        .filter(|l| l["level"] == "SEVERE")
        .collect();
    assert!(bad.is_empty(), "{name}: console errors {bad:?}");
}

#[test]
#[cfg_attr(
    not(gonio_browser),
    ignore = "needs /usr/bin/chromium and /usr/bin/chromedriver (Debian packages chromium, chromium-driver)"
)]
fn report_page_works_in_chromium() {
    // An anisotropic table (ψ, σ, φ, θ all interpolated) and a plane-symmetric one.
    let aniso = tmp("aniso.gonio");
    gonio(
        &["generate", "ggx-aniso", "-o", aniso.to_str().unwrap()],
        None,
    );
    let ddr = tmp("blinn.ddr");
    let blinn = tmp("blinn.gonio");
    gonio(&["generate", "blinn", "-o", blinn.to_str().unwrap()], None);
    gonio(
        &["convert", blinn.to_str().unwrap(), ddr.to_str().unwrap()],
        None,
    );
    let driver = Driver::start();
    check_report(&driver, &aniso, &aniso);
    check_report(&driver, &ddr, &ddr);
}

/// A measurement: the page evaluates the table `gonio convert --resample` makes of it.
#[test]
#[cfg_attr(
    not(gonio_browser),
    ignore = "needs /usr/bin/chromium and /usr/bin/chromedriver (Debian packages chromium, chromium-driver)"
)]
fn report_of_a_measurement_evaluates_its_resampled_table() {
    let rgl = tmp("lambert-rgl.bsdf");
    gonio(
        &[
            "generate",
            "phong",
            "--to",
            "rgl",
            "-o",
            rgl.to_str().unwrap(),
        ],
        None,
    );
    let table = tmp("lambert-rgl-resampled.gonio");
    gonio(
        &[
            "convert",
            rgl.to_str().unwrap(),
            table.to_str().unwrap(),
            "--resample",
            "--quiet",
        ],
        None,
    );
    let driver = Driver::start();
    check_report(&driver, &rgl, &table);
}
