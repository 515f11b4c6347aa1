//! Shell completions load, the man page renders, and the pages in docs/man are
//! what the program generates (`UPDATE_DOCS=1` rewrites them).

use std::process::Command;

fn gen(args: &[&str]) -> Vec<u8> {
    let o = Command::new(crate::common::bin()).args(args).output().unwrap();
    assert!(o.status.success(), "{args:?}: {}", String::from_utf8_lossy(&o.stderr));
    o.stdout
}

#[test]
fn completions_for_every_shell_parse() {
    let dir = std::env::temp_dir().join(format!("gc-compl-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    for (shell, check) in [("bash", "bash"), ("zsh", "zsh"), ("fish", "fish")] {
        let script = gen(&["completions", shell]);
        assert!(String::from_utf8_lossy(&script).contains("characterise"), "{shell}");
        let f = dir.join(format!("gyrocompass.{shell}"));
        std::fs::write(&f, &script).unwrap();
        match Command::new(check).arg("-n").arg(&f).output() {
            Ok(o) => assert!(o.status.success(), "{shell}: {}", String::from_utf8_lossy(&o.stderr)),
            Err(_) => eprintln!("skipped: {check} is not installed; its completions not parsed"),
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn the_man_page_renders_and_docs_man_is_current() {
    let page = gen(&["manpage"]);
    let text = String::from_utf8_lossy(&page);
    assert!(
        text.starts_with(".ie") || text.contains(".TH gyrocompass"),
        "{}",
        &text[..200.min(text.len())]
    );
    let dir = std::env::temp_dir().join(format!("gc-man-{}", std::process::id()));
    gen(&["manpage", "--dir", dir.to_str().unwrap()]);
    match Command::new("man")
        .arg("-l")
        .arg(dir.join("gyrocompass.1"))
        .env("MANPAGER", "cat")
        .env("PAGER", "cat")
        .output()
    {
        Ok(o) => {
            assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
            let shown = String::from_utf8_lossy(&o.stdout);
            assert!(shown.contains("NAME") && shown.contains("gyrocompass"), "{shown}");
        }
        Err(_) => eprintln!("skipped: man is not installed; the page was not rendered"),
    }
    let docs = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("docs/man");
    let mut names: Vec<String> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().to_string())
        .collect();
    names.sort();
    if std::env::var_os("UPDATE_DOCS").is_some() {
        let _ = std::fs::remove_dir_all(&docs);
        std::fs::create_dir_all(&docs).unwrap();
        for n in &names {
            std::fs::copy(dir.join(n), docs.join(n)).unwrap();
        }
    }
    for n in &names {
        let want = std::fs::read(dir.join(n)).unwrap();
        let have = std::fs::read(docs.join(n)).unwrap_or_default();
        assert!(
            want == have,
            "docs/man/{n} is stale: UPDATE_DOCS=1 cargo test --test cli completions"
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}
