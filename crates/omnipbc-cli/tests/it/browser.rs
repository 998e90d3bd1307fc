//! report.html in a real browser: headless Chromium, driven over the DevTools protocol
//! (a websocket to 127.0.0.1). The page must load without console errors or exceptions;
//! moving the time slider must draw the robot at the pose of timeseries.csv at the shown
//! time (read back from the SVG's transform, not from the page's data); the screenshot must
//! not be blank.
//!
//! Without Chromium the tests print "skipped", unless `OMNIPBC_REQUIRE_BROWSER=1` (set by
//! `.ci/run`), which makes a missing browser a failure. `OMNIPBC_CHROMIUM` names the browser
//! (default: `chromium`, `chromium-browser` or `google-chrome` on PATH);
//! `OMNIPBC_REPORT_SCREENSHOT=FILE` also saves the paper run's screenshot there.

#![allow(clippy::unwrap_used)] // in tests a failed unwrap is a failed test

use crate::common::{read_csv as csv, scenarios_dir, BIN};
use base64::Engine as _;
use serde_json::{json, Value};
use std::io::{BufRead, BufReader, Read, Write};
use std::net::TcpStream;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

fn browser() -> Option<PathBuf> {
    let required = std::env::var("OMNIPBC_REQUIRE_BROWSER").is_ok_and(|v| v == "1");
    let found = match std::env::var_os("OMNIPBC_CHROMIUM") {
        Some(p) => Some(PathBuf::from(p)),
        None => ["chromium", "chromium-browser", "google-chrome"]
            .iter()
            .find_map(|name| {
                std::env::var_os("PATH").and_then(|paths| {
                    std::env::split_paths(&paths)
                        .map(|d| d.join(name))
                        .find(|p| p.is_file())
                })
            }),
    };
    match found {
        Some(p) => Some(p),
        None if required => panic!(
            "OMNIPBC_REQUIRE_BROWSER=1 but no Chromium found (apt-get install chromium, or set OMNIPBC_CHROMIUM)"
        ),
        None => {
            eprintln!("skipped: no Chromium on PATH (set OMNIPBC_CHROMIUM or install chromium)");
            None
        }
    }
}

/// A headless Chromium and a DevTools session with its one page.
struct Browser {
    _turn: std::sync::MutexGuard<'static, ()>,
    child: Child,
    ws: tungstenite::WebSocket<tungstenite::stream::MaybeTlsStream<TcpStream>>,
    next_id: u64,
    /// Console errors and exceptions seen so far.
    errors: Vec<String>,
    _profile: tempfile::TempDir,
}

impl Drop for Browser {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// `GET path` from the DevTools HTTP endpoint (it keeps the connection open: the body is read
/// by its Content-Length).
fn http_get(port: u16, path: &str) -> String {
    let s = TcpStream::connect(("127.0.0.1", port)).expect("DevTools HTTP");
    s.set_read_timeout(Some(Duration::from_secs(30))).unwrap();
    write!(&s, "GET {path} HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\n\r\n").unwrap();
    let mut r = BufReader::new(s);
    let mut len = 0usize;
    loop {
        let mut line = String::new();
        r.read_line(&mut line).expect("DevTools HTTP header");
        let line = line.trim_end();
        if line.is_empty() {
            break;
        }
        if let Some((k, v)) = line.split_once(':') {
            if k.eq_ignore_ascii_case("content-length") {
                len = v.trim().parse().expect("Content-Length");
            }
        }
    }
    let mut body = vec![0; len];
    r.read_exact(&mut body).expect("DevTools HTTP body");
    String::from_utf8(body).expect("UTF-8")
}

/// One browser at a time (each is several processes; the machine may be small).
static ONE_AT_A_TIME: std::sync::Mutex<()> = std::sync::Mutex::new(());

impl Browser {
    fn start(exe: &Path) -> Browser {
        let turn = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
        let profile = tempfile::tempdir().unwrap();
        let mut child = Command::new(exe)
            .args([
                "--headless",
                "--no-sandbox",
                "--disable-gpu",
                "--disable-quic",
                "--no-first-run",
                "--disable-background-networking",
                "--disable-component-update",
                "--disable-sync",
                "--hide-scrollbars",
                "--window-size=1100,1500",
                "--remote-debugging-port=0",
            ])
            .arg(format!("--user-data-dir={}", profile.path().display()))
            .arg("about:blank")
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap_or_else(|e| panic!("{}: {e}", exe.display()));
        // "DevTools listening on ws://127.0.0.1:PORT/devtools/browser/ID" on stderr.
        let stderr = child.stderr.take().unwrap();
        let (tx, rx) = std::sync::mpsc::channel();
        std::thread::spawn(move || {
            for line in BufReader::new(stderr).lines().map_while(Result::ok) {
                if let Some(url) = line.split("DevTools listening on ").nth(1) {
                    let _ = tx.send(url.trim().to_string());
                }
            }
        });
        let url = rx
            .recv_timeout(Duration::from_secs(60))
            .expect("Chromium did not print its DevTools address");
        let port: u16 = url
            .trim_start_matches("ws://127.0.0.1:")
            .split('/')
            .next()
            .and_then(|p| p.parse().ok())
            .unwrap_or_else(|| panic!("DevTools address {url}"));
        let list: Value = serde_json::from_str(&http_get(port, "/json/list")).expect("target list");
        let page = list
            .as_array()
            .and_then(|a| a.iter().find(|t| t["type"] == "page"))
            .expect("a page target");
        let ws_url = page["webSocketDebuggerUrl"].as_str().unwrap().to_string();
        let (ws, _) = tungstenite::connect(ws_url).expect("DevTools websocket");
        let stream = match ws.get_ref() {
            tungstenite::stream::MaybeTlsStream::Plain(s) => s,
            _ => unreachable!("plain ws to 127.0.0.1"),
        };
        stream
            .set_read_timeout(Some(Duration::from_secs(60)))
            .unwrap();
        let mut b = Browser {
            _turn: turn,
            child,
            ws,
            next_id: 0,
            errors: vec![],
            _profile: profile,
        };
        b.call("Runtime.enable", json!({}));
        b.call("Log.enable", json!({}));
        b.call("Page.enable", json!({}));
        b
    }

    /// Records console errors and exceptions from an event.
    fn note(&mut self, ev: &Value) {
        let p = &ev["params"];
        match ev["method"].as_str() {
            Some("Runtime.exceptionThrown") => self.errors.push(format!(
                "exception: {}",
                p["exceptionDetails"]["exception"]["description"]
                    .as_str()
                    .or(p["exceptionDetails"]["text"].as_str())
                    .unwrap_or("?")
            )),
            Some("Runtime.consoleAPICalled") if p["type"] == "error" || p["type"] == "assert" => {
                self.errors
                    .push(format!("console.{}: {}", p["type"], p["args"]))
            }
            Some("Log.entryAdded") if p["entry"]["level"] == "error" => self.errors.push(format!(
                "log: {}",
                p["entry"]["text"].as_str().unwrap_or("?")
            )),
            _ => {}
        }
    }

    fn read(&mut self) -> Value {
        loop {
            match self.ws.read().expect("DevTools message") {
                tungstenite::Message::Text(t) => return serde_json::from_str(&t).unwrap(),
                tungstenite::Message::Close(_) => panic!("DevTools closed the connection"),
                _ => {}
            }
        }
    }

    fn call(&mut self, method: &str, params: Value) -> Value {
        self.next_id += 1;
        let id = self.next_id;
        let msg = json!({"id": id, "method": method, "params": params});
        self.ws
            .send(tungstenite::Message::Text(msg.to_string().into()))
            .expect("send");
        loop {
            let v = self.read();
            if v["id"] == id {
                assert!(v.get("error").is_none(), "{method}: {}", v["error"]);
                return v["result"].clone();
            }
            self.note(&v);
        }
    }

    /// Navigates and waits for the load event.
    fn open(&mut self, url: &str) {
        self.call("Page.navigate", json!({"url": url}));
        let deadline = Instant::now() + Duration::from_secs(60);
        loop {
            assert!(Instant::now() < deadline, "{url} did not load");
            let v = self.read();
            if v["method"] == "Page.loadEventFired" {
                break;
            }
            self.note(&v);
        }
        // Let the page's script run to its end and flush its console.
        self.eval("new Promise(r => requestAnimationFrame(() => r(1)))");
    }

    /// Evaluates `expr` in the page (awaiting a promise); returns its JSON value.
    fn eval(&mut self, expr: &str) -> Value {
        let r = self.call(
            "Runtime.evaluate",
            json!({"expression": expr, "returnByValue": true, "awaitPromise": true}),
        );
        assert!(
            r.get("exceptionDetails").is_none(),
            "{expr}: {}",
            r["exceptionDetails"]
        );
        r["result"]["value"].clone()
    }

    fn screenshot(&mut self) -> Vec<u8> {
        let r = self.call("Page.captureScreenshot", json!({"format": "png"}));
        base64::engine::general_purpose::STANDARD
            .decode(r["data"].as_str().unwrap())
            .unwrap()
    }
}

/// Moves the slider to frame `k` as a user does (value, then an `input` event); returns
/// (time shown, pose drawn for each track, contact radii drawn for track 0).
fn slide(b: &mut Browser, k: usize) -> (f64, Vec<[f64; 3]>, Vec<f64>) {
    let v = b.eval(&format!(
        "(() => {{ const s = document.getElementById('slider'); s.value = '{k}'; \
         s.dispatchEvent(new Event('input')); const r = window.omnipbcReport; \
         const poses = []; for (let i = 0; i < r.tracks; i++) {{ const p = r.drawnPose(i); \
         poses.push([p.x, p.y, p.theta]); }} \
         return {{t: r.shownTime(), poses: poses, L: [0, 1, 2].map(j => r.drawnContactRadius(0, j))}}; }})()"
    ));
    let poses = v["poses"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| {
            let a = p.as_array().unwrap();
            [0, 1, 2].map(|i| a[i].as_f64().unwrap())
        })
        .collect();
    let l = v["L"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    (v["t"].as_f64().unwrap(), poses, l)
}

/// The CSV row at time `t` (the page shows CSV rows' times, rounded to 1e-6 s).
fn row_at(rows: &[Vec<f64>], t: f64) -> &[f64] {
    rows.iter()
        .min_by(|a, b| (a[0] - t).abs().total_cmp(&(b[0] - t).abs()))
        .filter(|r| (r[0] - t).abs() < 2e-6)
        .unwrap_or_else(|| panic!("no CSV row at t = {t}"))
}

fn angle_diff(a: f64, b: f64) -> f64 {
    let d = (a - b).rem_euclid(std::f64::consts::TAU);
    d.min(std::f64::consts::TAU - d)
}

/// Distinct colours and the share of pixels that differ from the top-left (background) one.
fn picture_stats(png_bytes: &[u8]) -> (usize, f64, (u32, u32)) {
    let decoder = png::Decoder::new(png_bytes);
    let mut reader = decoder.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut buf).unwrap();
    let ch = info.color_type.samples();
    let px: Vec<&[u8]> = buf[..info.buffer_size()].chunks(ch).collect();
    let bg = px[0];
    let colours: std::collections::HashSet<&[u8]> = px.iter().copied().collect();
    let other = px.iter().filter(|p| **p != bg).count();
    (
        colours.len(),
        other as f64 / px.len() as f64,
        (info.width, info.height),
    )
}

fn omnipbc(args: &[&str], out: &Path) {
    let o = Command::new(BIN)
        .args(args)
        .arg("--out")
        .arg(out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}

fn file_url(p: &Path) -> String {
    format!("file://{}", p.canonicalize().unwrap().display())
}

#[test]
fn paper_report_renders_and_its_slider_draws_the_csv_pose() {
    let Some(exe) = browser() else { return };
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("paper");
    let scenario = scenarios_dir().join("paper-circle.toml");
    omnipbc(&["run", scenario.to_str().unwrap()], &out);
    let report = out.join("report.html");
    let size = std::fs::metadata(&report).unwrap().len();
    eprintln!("paper-circle report.html: {size} bytes");
    let (head, rows) = csv(&out.join("timeseries.csv"));
    let col = |n: &str| head.iter().position(|h| h == n).unwrap();
    let (x, y, th) = (col("x"), col("y"), col("theta"));
    let l = [col("L1"), col("L2"), col("L3")];

    let mut b = Browser::start(&exe);
    b.open(&file_url(&report));
    assert!(b.errors.is_empty(), "console errors: {:?}", b.errors);
    let frames = b.eval("window.omnipbcReport.frames").as_u64().unwrap() as usize;
    assert!(frames > 100 && frames <= 1001, "{frames}");
    let mut seen = Vec::new();
    for k in [frames / 7, frames / 2, frames - 1, 3 * frames / 4] {
        let (t, poses, radii) = slide(&mut b, k);
        let row = row_at(&rows, t);
        let p = poses[0];
        assert!(
            (p[0] - row[x]).abs() < 2e-6,
            "t = {t}: x {} vs {}",
            p[0],
            row[x]
        );
        assert!(
            (p[1] - row[y]).abs() < 2e-6,
            "t = {t}: y {} vs {}",
            p[1],
            row[y]
        );
        assert!(
            angle_diff(p[2], row[th]) < 2e-6,
            "t = {t}: theta {} vs {}",
            p[2],
            row[th]
        );
        for j in 0..3 {
            assert!((radii[j] - row[l[j]]).abs() < 1e-5, "t = {t}: L{}", j + 1);
        }
        seen.push((t, p));
    }
    // Different slider positions: different times and poses.
    assert!(seen
        .windows(2)
        .all(|w| w[0].0 != w[1].0 && w[0].1 != w[1].1));
    // The last frame is the CSV's last row.
    assert_eq!(row_at(&rows, seen[2].0)[0], rows.last().unwrap()[0]);

    // Play advances the time.
    slide(&mut b, 0);
    b.eval(
        "document.getElementById('speed').value = '10'; document.getElementById('play').click(); 1",
    );
    b.eval("new Promise(r => setTimeout(() => r(1), 400))");
    let t_play = b.eval("window.omnipbcReport.shownTime()").as_f64().unwrap();
    assert!(t_play > 0.5, "after playing 0.4 s at 10x: t = {t_play}");
    b.eval("document.getElementById('play').click(); 1");

    slide(&mut b, frames / 2);
    let shot = b.screenshot();
    let (colours, share, dims) = picture_stats(&shot);
    assert!(dims.0 >= 800 && dims.1 >= 600, "{dims:?}");
    assert!(colours > 50, "{colours} colours: blank?");
    assert!(share > 0.03, "{share}: blank?");
    if let Some(path) = std::env::var_os("OMNIPBC_REPORT_SCREENSHOT") {
        std::fs::write(&path, &shot).unwrap();
    }
    assert!(b.errors.is_empty(), "console errors: {:?}", b.errors);
}

#[test]
fn compare_report_puts_every_controller_on_the_stage() {
    let Some(exe) = browser() else { return };
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("cmp");
    let scenario = scenarios_dir().join("paper-circle-nominal.toml");
    let kinds = ["passivity", "pd-plus", "kinematic"];
    omnipbc(
        &[
            "compare",
            scenario.to_str().unwrap(),
            "--controllers",
            &kinds.join(","),
            "--no-plots",
        ],
        &out,
    );
    let mut b = Browser::start(&exe);
    b.open(&file_url(&out.join("report.html")));
    assert!(b.errors.is_empty(), "console errors: {:?}", b.errors);
    assert_eq!(b.eval("window.omnipbcReport.tracks"), json!(kinds.len()));
    let frames = b.eval("window.omnipbcReport.frames").as_u64().unwrap() as usize;
    let (t, poses, _) = slide(&mut b, frames / 3);
    let mut distinct = Vec::new();
    for (i, kind) in kinds.iter().enumerate() {
        let (head, rows) = csv(&out.join(kind).join("timeseries.csv"));
        let col = |n: &str| head.iter().position(|h| h == n).unwrap();
        let row = row_at(&rows, t);
        let p = poses[i];
        assert!((p[0] - row[col("x")]).abs() < 2e-6, "{kind}");
        assert!((p[1] - row[col("y")]).abs() < 2e-6, "{kind}");
        assert!(angle_diff(p[2], row[col("theta")]) < 2e-6, "{kind}");
        distinct.push(p);
    }
    assert!(distinct.windows(2).all(|w| w[0] != w[1]), "{distinct:?}");
    assert!(b.errors.is_empty(), "console errors: {:?}", b.errors);
}

#[test]
fn the_console_check_catches_a_page_error() {
    // The harness itself: a page that throws and logs an error is caught.
    let Some(exe) = browser() else { return };
    let tmp = tempfile::tempdir().unwrap();
    let page = tmp.path().join("bad.html");
    std::fs::write(
        &page,
        "<!DOCTYPE html><html><body><script>console.error('boom'); undefinedFunction();</script></body></html>",
    )
    .unwrap();
    let mut b = Browser::start(&exe);
    b.open(&file_url(&page));
    assert!(
        b.errors.iter().any(|e| e.contains("boom")),
        "{:?}",
        b.errors
    );
    assert!(
        b.errors.iter().any(|e| e.contains("undefinedFunction")),
        "{:?}",
        b.errors
    );
}

#[test]
fn sweep_report_lists_the_runs() {
    let Some(exe) = browser() else { return };
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("sw");
    let scenario = scenarios_dir().join("paper-circle-nominal.toml");
    omnipbc(
        &[
            "sweep",
            scenario.to_str().unwrap(),
            "--set",
            "controller.kp[0]=10..30:3",
            "--set",
            "controller.kp[1]=10..30:2",
        ],
        &out,
    );
    let mut b = Browser::start(&exe);
    b.open(&file_url(&out.join("report.html")));
    assert!(b.errors.is_empty(), "console errors: {:?}", b.errors);
    assert_eq!(
        b.eval("document.querySelectorAll('#results tbody tr').length"),
        json!(6)
    );
    assert_eq!(
        b.eval("document.querySelectorAll('.figure svg').length"),
        json!(1)
    );
}
