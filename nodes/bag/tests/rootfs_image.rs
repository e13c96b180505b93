//! The Debian-only image: `scripts/rootfs-build` makes the root filesystem (mmdebstrap + our
//! executables, params, KG, models, the office bag), and the executables run inside it (chroot):
//! the collision gate replays the bundled bag with `params/leo.yaml`, `bag info` reads the result,
//! the demo (`ste-vln`, the README's main job) reaches the water dispenser with the image's world,
//! KG, params and models, and `bag record` / `bag play` round-trip a bag inside a private network
//! namespace.
//!
//! It downloads Debian packages, so it runs only with `STE_ROOTFS_TEST=1` (and needs root for
//! chroot, plus mmdebstrap). The other executables are copied when built (`cargo build -p
//! navigator -p kg -p sim`).

mod support;

use std::path::{Path, PathBuf};
use std::process::Command;

fn enabled() -> bool {
    if std::env::var("STE_ROOTFS_TEST").is_ok_and(|v| v == "1") {
        return true;
    }
    println!(
        "SKIP: the root-filesystem image test downloads Debian packages; run with STE_ROOTFS_TEST=1"
    );
    false
}

fn chroot(rootfs: &Path, argv: &[&str]) -> std::process::Output {
    // The child's PATH also finds chroot itself (in /usr/sbin).
    Command::new("chroot")
        .arg(rootfs)
        .args(argv)
        .env_clear()
        .env("PATH", "/usr/local/bin:/usr/bin:/bin:/usr/sbin:/sbin")
        .env("HOME", "/root")
        .output()
        .expect("running chroot")
}

fn ok(o: &std::process::Output, what: &str) -> String {
    let out = String::from_utf8_lossy(&o.stdout).into_owned();
    assert!(
        o.status.success(),
        "{what} failed ({}):\n{out}\n{}",
        o.status,
        String::from_utf8_lossy(&o.stderr)
    );
    out
}

#[test]
#[allow(clippy::disallowed_methods)] // the build time is reported, not used
fn executables_run_inside_the_debian_root_filesystem() {
    if !enabled() {
        return;
    }
    let bin_dir = PathBuf::from(env!("CARGO_BIN_EXE_bag"))
        .parent()
        .unwrap()
        .to_path_buf();
    assert!(
        bin_dir.join("collision_gate").is_file(),
        "build the gate first: cargo build -p collision_gate"
    );
    let tmp = tempfile::tempdir().unwrap();
    let rootfs = tmp.path().join("rootfs");
    let t0 = std::time::Instant::now();
    let o = Command::new(support::repo_root().join("scripts/rootfs-build"))
        .arg("--out")
        .arg(&rootfs)
        .arg("--tar")
        .arg(tmp.path().join("rootfs.tar"))
        .arg("--bin-dir")
        .arg(&bin_dir)
        .output()
        .unwrap();
    ok(&o, "scripts/rootfs-build");
    println!(
        "root filesystem built in {:.0} s",
        t0.elapsed().as_secs_f64()
    );
    assert!(tmp.path().join("rootfs.tar").metadata().unwrap().len() > 10_000_000);
    // The gate, with the image's params, on the image's bag.
    ok(
        &chroot(
            &rootfs,
            &[
                "collision_gate",
                "replay",
                "--input",
                "/opt/ste-vln/bags/office/office.mcap",
                "--output",
                "/tmp/gated.mcap",
                "--params-file",
                "/opt/ste-vln/params/leo.yaml",
            ],
        ),
        "collision_gate replay inside the root filesystem",
    );
    let info = ok(
        &chroot(&rootfs, &["bag", "info", "/tmp/gated.mcap", "--json"]),
        "bag info inside the root filesystem",
    );
    let v: serde_json::Value = serde_json::from_str(&info).unwrap();
    let cmd = v["topics"]
        .as_array()
        .unwrap()
        .iter()
        .find(|t| t["name"] == "/cmd_vel")
        .expect("/cmd_vel in the gated bag");
    assert!(cmd["count"].as_u64().unwrap() > 0);
    // The demo KG and the params are where the navigator's defaults expect them.
    for f in [
        "opt/ste-vln/data/demo_kg/demo.kg",
        "opt/ste-vln/params/leo.yaml",
        "opt/ste-vln/launch/ste_vln.launch.xml",
    ] {
        assert!(rootfs.join(f).is_file(), "{f} missing from the image");
    }
    if rootfs.join("usr/local/bin/kg").is_file() {
        ok(
            &chroot(&rootfs, &["kg", "--help"]),
            "kg --help inside the root filesystem",
        );
    }
    if rootfs.join("usr/local/bin/navigator").is_file() {
        ok(
            &chroot(&rootfs, &["navigator", "--help"]),
            "navigator --help inside the root filesystem",
        );
    }
    // The demo (the README's main job) inside the image: its world, KG, params and models.
    if rootfs.join("usr/local/bin/ste-vln").is_file()
        && rootfs
            .join("opt/ste-vln/models/efficientnet-lite0/model.onnx")
            .is_file()
    {
        let o = Command::new("chroot")
            .arg(&rootfs)
            .args([
                "sh",
                "-c",
                "cd /opt/ste-vln && ste-vln --world worlds/office.yaml --out /tmp/demo",
            ])
            .env_clear()
            .env("PATH", "/usr/local/bin:/usr/bin:/bin:/usr/sbin:/sbin")
            .env("STE_MODEL_DIR", "/opt/ste-vln/models/all-MiniLM-L6-v2")
            .env("STE_VIEW_MODEL_DIR", "/opt/ste-vln/models")
            .output()
            .unwrap();
        let out = ok(&o, "the demo (ste-vln) inside the root filesystem");
        assert!(out.contains("result: SUCCESS"), "{out}");
        assert!(rootfs.join("tmp/demo/demo.mcap").is_file(), "{out}");
    } else {
        panic!(
            "the image lacks ste-vln or the models: build ste-vln and run scripts/fetch_models.sh"
        );
    }
    // DDS inside the image: play the gated bag while recording it, in a private namespace.
    let script = "ip link set lo up; ip link set lo multicast on; ip route add 224.0.0.0/4 dev lo; \
        bag record /cmd_vel -o /tmp/rec & r=$!; sleep 2; \
        bag play /tmp/gated.mcap --topics /cmd_vel --rate 4 --delay 2 --disable-keyboard-controls; \
        sleep 1; kill -INT $r; wait $r";
    let o = Command::new("unshare")
        .args(["-n", "chroot"])
        .arg(&rootfs)
        .args(["sh", "-c", script])
        .env_clear()
        .env("PATH", "/usr/local/bin:/usr/bin:/bin:/usr/sbin:/sbin")
        .output()
        .unwrap();
    ok(&o, "bag record + play inside the root filesystem");
    let rec = ste_rosbag::Bag::open(rootfs.join("tmp/rec")).unwrap();
    let gated = ste_rosbag::Bag::open(rootfs.join("tmp/gated.mcap")).unwrap();
    assert_eq!(
        rec.info().topic("/cmd_vel").map(|t| t.message_count),
        gated.info().topic("/cmd_vel").map(|t| t.message_count),
        "every /cmd_vel played inside the image was recorded inside it"
    );
}
