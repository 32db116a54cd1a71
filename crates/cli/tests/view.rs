//! `pathtracer view`: starts, serves its page on the port it prints, stops cleanly on Ctrl-C.
use std::io::{BufRead, BufReader, Read, Write};
use std::net::TcpStream;
use std::time::{Duration, Instant};

fn get(addr: &str, path: &str) -> String {
    let mut s = TcpStream::connect(addr).unwrap();
    s.set_read_timeout(Some(Duration::from_secs(10))).unwrap();
    write!(s, "GET {path} HTTP/1.1\r\nHost: {addr}\r\nConnection: close\r\n\r\n").unwrap();
    let mut out = String::new();
    s.read_to_string(&mut out).unwrap();
    out
}

#[test]
fn view_serves_the_page_and_stops_on_ctrl_c() {
    let scene = concat!(env!("CARGO_MANIFEST_DIR"), "/../../scenes/cornell.dae");
    let dir = std::env::temp_dir().join(format!("pathtracer-view-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_pathtracer"))
        .current_dir(&dir)
        .args(["view", scene, "--no-open", "--port", "0", "-r", "64", "48", "-s", "4", "-t", "1"])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let mut line = String::new();
    BufReader::new(child.stdout.take().unwrap()).read_line(&mut line).unwrap();
    let addr = line
        .split("http://")
        .nth(1)
        .and_then(|r| r.split('/').next())
        .unwrap_or_else(|| panic!("no URL in {line:?}"))
        .to_string();
    assert!(addr.starts_with("127.0.0.1:"), "{line}");
    let page = get(&addr, "/");
    assert!(page.starts_with("HTTP/1.1 200") && page.contains("<canvas"), "{page}");
    assert!(get(&addr, "/%2e%2e/Cargo.toml").starts_with("HTTP/1.1 400"));
    let status = std::process::Command::new("kill").args(["-INT", &child.id().to_string()]).status().unwrap();
    assert!(status.success());
    let t0 = Instant::now();
    let code = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break s;
        }
        assert!(t0.elapsed() < Duration::from_secs(10), "still running 10 s after SIGINT");
        std::thread::sleep(Duration::from_millis(50));
    };
    let mut stderr = String::new();
    child.stderr.take().unwrap().read_to_string(&mut stderr).unwrap();
    assert!(code.success(), "{code}: {stderr}");
    assert!(stderr.contains("stopping"), "{stderr}");
    let _ = std::fs::remove_dir_all(&dir);
}
