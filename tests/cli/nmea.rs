//! `--nmea-out`: the result handed on as NMEA 0183, read back with the `nmea`
//! crate over a pseudo-terminal (a serial line) and over UDP on localhost, each
//! value checked against the JSON result.

use std::io::Read;
use std::process::Command;

/// The two sentences, as sent: `$HEHDT` parsed by the `nmea` crate (HDT's field
/// layout: heading, `T`), `$PGYCA` checked field by field.
fn check(sentences: &[String], m: &serde_json::Value) {
    assert_eq!(sentences.len(), 2, "{sentences:?}");
    for s in sentences {
        assert!(s.ends_with("\r\n") && s.starts_with('$') && s.len() <= 82, "{s:?}");
        // The checksum: the XOR of everything between `$` and `*`, two hex digits.
        let (body, sum) = s[1..s.len() - 2].split_once('*').unwrap();
        assert_eq!(u8::from_str_radix(sum, 16).unwrap(), body.bytes().fold(0, |c, b| c ^ b));
        assert_eq!(sum, sum.to_uppercase());
    }
    let hdt = match nmea::parse_str(sentences[0].trim_end()).unwrap() {
        nmea::ParseResult::HDT(h) => h,
        other => panic!("not HDT: {other:?}"),
    };
    let sentence = nmea::parse_nmea_sentence(sentences[0].trim_end()).unwrap();
    assert_eq!(sentence.talker_id, "HE", "a north-seeking gyro's talker");
    let az = m["azimuth"]["deg"].as_f64().unwrap();
    assert!((hdt.heading.unwrap() as f64 - az).abs() < 0.0006, "{hdt:?} against {az}");
    let body = sentences[1].trim_end().split('*').next().unwrap();
    let f: Vec<&str> = body.split(',').collect();
    assert_eq!(f[0], "$PGYCA");
    let num = |i: usize| f[i].parse::<f64>().unwrap();
    for (i, key) in
        [(1, "/pitch/deg"), (2, "/roll/deg"), (3, "/azimuth/sigma_deg"), (4, "/azimuth/p90_deg")]
    {
        let want = m.pointer(key).unwrap().as_f64().unwrap();
        assert!((num(i) - want).abs() < 0.00006, "{key}: {} against {want}", f[i]);
    }
    assert!((num(5) - m["latitude_deg"].as_f64().unwrap()).abs() < 0.00006);
    let quality = if m["warnings"].as_array().unwrap().is_empty() { "A" } else { "W" };
    assert_eq!(f[6], quality);
}

fn measure(target: &str) -> serde_json::Value {
    let o = Command::new(crate::common::bin())
        .args(["measure", "--lat", "55.7", "--port", "sim", "--dwell", "20s", "--nmea-out", target])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(!String::from_utf8_lossy(&o.stderr).contains("not sent"));
    serde_json::from_slice(&o.stdout).unwrap()
}

#[test]
fn the_sentences_reach_a_listener_on_udp_and_say_what_the_json_says() {
    let sock = std::net::UdpSocket::bind("127.0.0.1:0").unwrap();
    sock.set_read_timeout(Some(std::time::Duration::from_secs(30))).unwrap();
    let port = sock.local_addr().unwrap().port();
    let m = measure(&format!("udp:127.0.0.1:{port}"));
    let mut got = vec![];
    let mut buf = [0u8; 256];
    for _ in 0..2 {
        let n = sock.recv(&mut buf).unwrap();
        got.push(String::from_utf8(buf[..n].to_vec()).unwrap());
    }
    check(&got, &m);
}

#[cfg(unix)]
#[test]
fn the_sentences_reach_a_serial_line_and_say_what_the_json_says() {
    // A pseudo-terminal stands in for the serial line to the next device.
    let (mut master, slave, name) = crate::common::pty();
    let reader = std::thread::spawn(move || {
        let mut all = String::new();
        let mut buf = [0u8; 256];
        while all.matches("\r\n").count() < 2 {
            let n = master.read(&mut buf).unwrap();
            assert!(n > 0, "the line closed before two sentences: {all:?}");
            all.push_str(&String::from_utf8_lossy(&buf[..n]));
        }
        all
    });
    let m = measure(&format!("serial:{name}:4800"));
    let all = reader.join().unwrap();
    drop(slave);
    let got: Vec<String> = all.split_inclusive("\r\n").map(String::from).collect();
    check(&got, &m);
}

#[test]
fn a_target_that_cannot_be_reached_is_a_warning_and_the_result_still_reaches_stdout() {
    let o = Command::new(crate::common::bin())
        .args(["measure", "--lat", "55.7", "--port", "sim", "--dwell", "20s"])
        .args(["--nmea-out", "serial:/nonexistent/tty"])
        .output()
        .unwrap();
    assert!(o.status.success());
    let m: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert!(m["azimuth"]["deg"].is_number());
    assert!(String::from_utf8_lossy(&o.stderr).contains("--nmea-out"));
    // A FIFO is not a file the sentences are appended to: a warning, not a hang.
    let dir = std::env::temp_dir().join(format!("gc-nmea-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let fifo = dir.join("fifo");
    let _ = std::fs::remove_file(&fifo);
    assert!(Command::new("mkfifo").arg(&fifo).status().unwrap().success());
    let o = Command::new(crate::common::bin())
        .args(["measure", "--lat", "55.7", "--port", "sim", "--dwell", "20s", "--nmea-out"])
        .arg(format!("file:{}", fifo.display()))
        .output()
        .unwrap();
    assert!(o.status.success() && !o.stdout.is_empty());
    assert!(String::from_utf8_lossy(&o.stderr).contains("not sent"));
    let _ = std::fs::remove_dir_all(&dir);
}
