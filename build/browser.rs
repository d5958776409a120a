// Build-script fragment: sets `cfg(gonio_browser)` when Debian's Chromium and ChromeDriver are
// installed (/usr/bin/chromium, /usr/bin/chromedriver), so that the test driving the HTML
// report in a real browser is compiled `#[ignore]`d with a reason where they are not. `.ci/run`
// installs them.

fn browser() {
    println!("cargo::rustc-check-cfg=cfg(gonio_browser)");
    // /usr/bin changes when a package is installed: rerun then.
    println!("cargo::rerun-if-changed=/usr/bin");
    let have = ["/usr/bin/chromium", "/usr/bin/chromedriver"]
        .iter()
        .all(|p| std::path::Path::new(p).is_file());
    if have {
        println!("cargo::rustc-cfg=gonio_browser");
    }
}
