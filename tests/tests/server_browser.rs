//! The clinic pages in a real browser: Debian's chromium, headless, driven through
//! chromedriver by fantoccini, against the built binary's `serve`. What a therapist does:
//! add a patient (a bad value first), plan, save, find the plan in the history, print the
//! setup sheet, and plan an infeasible patient through the advice. Screenshots of every
//! page are written to target/screenshots for a person to look at.
//!
//! Needs `chromium` and `chromium-driver` (`.ci/run` installs them). Without them the test
//! says so and passes on a developer's machine, but fails under CI (`CI` set).

use std::net::TcpListener;
use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use fantoccini::{Client, ClientBuilder, Locator};
use rehabplan_tests::server::Server;

struct Driver(Child);

impl Drop for Driver {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

fn find_program(names: &[&str]) -> Option<PathBuf> {
    let path = std::env::var_os("PATH")?;
    names
        .iter()
        .flat_map(|n| std::env::split_paths(&path).map(move |d| d.join(n)))
        .find(|p| p.is_file())
}

/// chromedriver on a free loopback port, and its URL.
fn start_driver(chromedriver: &PathBuf) -> (Driver, String) {
    let port = TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let child = Command::new(chromedriver)
        .arg(format!("--port={port}"))
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("chromedriver starts");
    let started = Instant::now();
    while std::net::TcpStream::connect(("127.0.0.1", port)).is_err() {
        assert!(
            started.elapsed() < Duration::from_secs(30),
            "chromedriver did not listen"
        );
        std::thread::sleep(Duration::from_millis(100));
    }
    (Driver(child), format!("http://127.0.0.1:{port}"))
}

async fn browser(driver_url: &str, chromium: &PathBuf) -> Client {
    let mut caps = serde_json::Map::new();
    caps.insert(
        "goog:chromeOptions".to_string(),
        serde_json::json!({
            "binary": chromium,
            "args": ["--headless", "--no-sandbox", "--disable-gpu", "--window-size=1200,1800"]
        }),
    );
    ClientBuilder::new(hyper_util::client::legacy::connect::HttpConnector::new())
        .capabilities(caps)
        .connect(driver_url)
        .await
        .expect("a chromium session")
}

fn screenshots() -> PathBuf {
    let dir = rehabplan_tests::binary()
        .parent()
        .and_then(|d| d.parent())
        .unwrap()
        .join("screenshots");
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

async fn shot(c: &Client, name: &str) {
    let png = c.screenshot().await.unwrap();
    std::fs::write(screenshots().join(format!("{name}.png")), png).unwrap();
}

/// The text of the element `css` matches, waiting (up to 60 s) for the page that has it: a
/// click that submits a form returns before the next page is there.
async fn text(c: &Client, css: &str) -> String {
    let started = Instant::now();
    loop {
        let found = match c.find(Locator::Css(css)).await {
            Ok(e) => e.text().await,
            Err(e) => Err(e),
        };
        match found {
            Ok(t) => return t,
            Err(e) if started.elapsed() > Duration::from_secs(60) => panic!("{css}: {e}"),
            Err(_) => tokio::time::sleep(Duration::from_millis(100)).await,
        }
    }
}

/// The text of `css` once `want` holds for it (the page after a click), up to 60 s.
async fn text_when(c: &Client, css: &str, want: impl Fn(&str) -> bool) -> String {
    let started = Instant::now();
    loop {
        let t = text(c, css).await;
        if want(&t) {
            return t;
        }
        assert!(
            started.elapsed() < Duration::from_secs(60),
            "{css} is still {t:?}"
        );
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
}

async fn type_into(c: &Client, name: &str, value: &str) {
    let input = c
        .find(Locator::Css(&format!("input[name='{name}']")))
        .await
        .unwrap();
    input.clear().await.unwrap();
    input.send_keys(value).await.unwrap();
}

async fn click(c: &Client, css: &str) {
    text(c, css).await;
    c.find(Locator::Css(css))
        .await
        .unwrap()
        .click()
        .await
        .unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_therapist_plans_saves_and_prints() {
    let (Some(chromium), Some(chromedriver)) = (
        find_program(&["chromium", "chromium-browser"]),
        find_program(&["chromedriver"]),
    ) else {
        assert!(
            std::env::var_os("CI").is_none(),
            "CI must install chromium and chromium-driver"
        );
        eprintln!("skipped: chromium or chromedriver is not installed (apt-get install chromium chromium-driver)");
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let server = Server::start(&dir.path().join("records.sqlite"));
    let (_driver, driver_url) = start_driver(&chromedriver);
    let c = browser(&driver_url, &chromium).await;

    // a new patient with a height in mm instead of cm: the message stands at the field
    c.goto(&server.url("/")).await.unwrap();
    shot(&c, "01-patients-empty").await;
    type_into(&c, "patient", "BR-0001").await;
    type_into(&c, "height_cm", "1780").await;
    type_into(&c, "weight_kg", "74").await;
    click(&c, "form[action='/patients'] button[type='submit']").await;
    let err = text(&c, "input[name='height_cm'] + .field-error").await;
    assert_eq!(
        err,
        "1780 is not allowed: must be a finite number in [100, 230] cm"
    );
    let bad = c
        .find(Locator::Css("input[name='height_cm']"))
        .await
        .unwrap();
    assert_eq!(
        bad.attr("aria-invalid").await.unwrap().as_deref(),
        Some("true")
    );
    assert_eq!(
        bad.prop("value").await.unwrap().as_deref(),
        Some("1780"),
        "what was typed stays"
    );
    shot(&c, "02-bad-value").await;
    type_into(&c, "height_cm", "178").await;
    click(&c, "form[action='/patients'] button[type='submit']").await;
    text_when(&c, "h1", |t| t == "Patient BR-0001").await;
    shot(&c, "03-patient").await;

    // plan with the knee focus, save it, find it in the history
    c.find(Locator::Css("select[name='focus']"))
        .await
        .unwrap()
        .select_by_value("knee")
        .await
        .unwrap();
    click(&c, "form[action$='/plan'] button[type='submit']").await;
    assert_eq!(text(&c, ".setting .big").await, "Set on the machine");
    let seat = text(&c, ".setting dd .big").await;
    assert!(seat.ends_with(" mm"), "{seat}");
    assert!(
        c.source().await.unwrap().contains("<svg"),
        "the figures are inline"
    );
    shot(&c, "04-plan").await;
    click(&c, "form[action$='/plans'] button[type='submit']").await;
    text_when(&c, "h1", |t| t.starts_with("Plan #1 for BR-0001")).await;
    shot(&c, "05-stored-plan").await;
    for (link, starts) in [
        ("FHIR R4B export", "{"),
        ("Cycle for OpenSim (.mot)", "rehabplan plan 1"),
    ] {
        let href = c
            .find(Locator::LinkText(link))
            .await
            .unwrap()
            .attr("href")
            .await
            .unwrap()
            .unwrap();
        let (status, body) = server.request("GET", &href, None);
        assert_eq!(status, 200, "{link}: {body}");
        assert!(
            body.starts_with(starts),
            "{link}: {}",
            &body[..body.len().min(200)]
        );
    }
    c.find(Locator::LinkText("Back to BR-0001"))
        .await
        .unwrap()
        .click()
        .await
        .unwrap();
    let history = text_when(&c, "table.history", |t| t.contains("current")).await;
    assert!(
        history.contains("#1") && history.contains("current"),
        "{history}"
    );
    assert!(history.contains(&format!("seat {seat}")), "{history}");

    // the printable setup sheet
    c.goto(&server.url("/plans/1/sheet")).await.unwrap();
    text_when(&c, "h1", |t| t.starts_with("Pedal trainer setup")).await;
    shot(&c, "06-setup-sheet").await;
    let pdf = c
        .print(fantoccini::wd::PrintConfiguration::default())
        .await
        .unwrap();
    assert!(pdf.starts_with(b"%PDF"), "the sheet prints");
    std::fs::write(screenshots().join("06-setup-sheet.pdf"), pdf).unwrap();

    // a patient the 131 mm crank cannot serve: nothing to set, and advice that plans
    c.goto(&server.url("/")).await.unwrap();
    type_into(&c, "patient", "BR-0002").await;
    type_into(&c, "height_cm", "150").await;
    type_into(&c, "weight_kg", "50").await;
    click(&c, "form[action='/patients'] button[type='submit']").await;
    text_when(&c, "h1", |t| t == "Patient BR-0002").await;
    click(&c, "form[action$='/plan'] button[type='submit']").await;
    assert_eq!(text(&c, ".nothing .big").await, "Nothing to set");
    shot(&c, "07-infeasible").await;
    let setting_shown = c.find(Locator::Css(".setting")).await.is_ok();
    assert!(
        !setting_shown,
        "no setting is shown for an infeasible patient"
    );
    c.find(Locator::LinkText("Plan with this change"))
        .await
        .unwrap()
        .click()
        .await
        .unwrap();
    text_when(&c, ".setting .big", |t| t == "Set on the machine").await;
    shot(&c, "08-advice-followed").await;

    c.close().await.unwrap();
}
