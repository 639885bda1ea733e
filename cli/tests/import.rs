//! `hilc import`: what it writes checks, an existing output is kept
//! unless `--force`, and a file it cannot import fails located.

use super::support::hilc;

const SMALL: &str = r#"<?xml version="1.0" encoding="UTF-8" ?>
<OpenSimDocument Version="40000">
  <Model name="small">
    <BodySet name="bodyset"><objects>
      <Body name="thigh_r"><mass>2</mass><mass_center>0 -0.2 0</mass_center><inertia>0.02 0.01 0.02 0 0 0</inertia></Body>
    </objects></BodySet>
    <JointSet name="jointset"><objects>
      <PinJoint name="hip_r">
        <socket_parent_frame>/ground</socket_parent_frame>
        <socket_child_frame>/bodyset/thigh_r</socket_child_frame>
        <coordinates><Coordinate name="hip_flexion_r"><range>-1 1</range></Coordinate></coordinates>
      </PinJoint>
    </objects></JointSet>
  </Model>
</OpenSimDocument>
"#;

fn folder(test: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("hilc-import-cli-{}-{test}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("a folder");
    dir
}

#[test]
fn import_writes_a_model_that_checks_and_keeps_an_existing_one() {
    let dir = folder("writes");
    let osim = dir.join("small.osim");
    std::fs::write(&osim, SMALL).expect("the model");
    let out = dir.join("small.hil");
    let (osim, out_s) = (
        osim.to_str().expect("a path"),
        out.to_str().expect("a path"),
    );
    let first = hilc(&["import", osim, "--out", out_s]);
    assert_eq!(
        first.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&first.stderr)
    );
    assert!(String::from_utf8_lossy(&first.stdout).contains("1 free coordinates"));
    let check = hilc(&["check", out_s]);
    assert_eq!(
        check.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&check.stderr)
    );

    std::fs::write(&out, "// mine\n").expect("an edit");
    let again = hilc(&["import", osim, "--out", out_s]);
    assert_eq!(again.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&again.stderr).contains("give --force to replace it"));
    assert_eq!(std::fs::read_to_string(&out).expect("kept"), "// mine\n");
    let forced = hilc(&["import", osim, "--out", out_s, "--force"]);
    assert_eq!(
        forced.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&forced.stderr)
    );
    assert!(
        std::fs::read_to_string(&out)
            .expect("replaced")
            .contains("joint hip_r: ground -> thigh_r")
    );

    let onto_itself = hilc(&["import", osim, "--out", osim, "--force"]);
    assert_eq!(onto_itself.status.code(), Some(2));
    let side = hilc(&["import", osim, "--out", out_s, "--force", "--side", "x"]);
    assert_eq!(side.status.code(), Some(2));
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn a_file_that_cannot_be_imported_fails_at_its_line() {
    let dir = folder("fails");
    let osim = dir.join("broken.osim");
    std::fs::write(
        &osim,
        SMALL
            .replace("<PinJoint", "<EllipsoidJoint")
            .replace("</PinJoint>", "</EllipsoidJoint>"),
    )
    .expect("the model");
    let out = dir.join("broken.hil");
    let r = hilc(&[
        "import",
        osim.to_str().expect("a path"),
        "--out",
        out.to_str().expect("a path"),
    ]);
    assert_eq!(r.status.code(), Some(1));
    let err = String::from_utf8_lossy(&r.stderr);
    assert!(
        err.contains("broken.osim:8:7") && err.contains("`EllipsoidJoint`"),
        "{err}"
    );
    assert!(!out.exists());
    let _ = std::fs::remove_dir_all(dir);
}
