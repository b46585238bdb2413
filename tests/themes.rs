//! `nxtscope themes [--check]`: every theme file that cannot be used is named, with its
//! line and key, and `--check` fails on them; a good user theme joins the list.

use std::process::Command;

fn themes(config: &std::path::Path, args: &[&str]) -> (Option<i32>, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_nxtscope"))
        .arg("themes")
        .args(args)
        .env("XDG_CONFIG_HOME", config)
        .output()
        .unwrap();
    (
        out.status.code(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn every_bad_theme_file_is_named_and_check_fails_on_them() {
    let config = tempfile::tempdir().unwrap();
    let dir = config.path().join("nxtscope").join("themes");
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("a.toml"), "angle = \"nope\"\n").unwrap();
    std::fs::write(dir.join("b.toml"), "x = [\n").unwrap();
    // A good one: the shipped dark theme with an orange angle.
    let dark =
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/themes/dark.toml")).unwrap();
    let sunset: String = dark
        .lines()
        .map(|l| {
            if l.starts_with("angle") {
                "angle = \"#ff8800\"".to_string()
            } else {
                l.to_string()
            }
        })
        .collect::<Vec<_>>()
        .join("\n");
    std::fs::write(dir.join("sunset.toml"), sunset).unwrap();
    let (code, out, err) = themes(config.path(), &["--check"]);
    assert_eq!(code, Some(1), "{out}{err}");
    assert!(
        out.contains("themes: dark, light, high-contrast, monochrome, sunset"),
        "{out}"
    );
    assert!(
        out.contains("a.toml: line 1, key 'angle': 'nope' is not a colour"),
        "{out}"
    );
    assert!(
        out.contains("b.toml: line 1") && out.contains("not valid TOML"),
        "{out}"
    );
    assert!(err.contains("2 theme files cannot be used"), "{err}");
    // Without --check it lists them and succeeds.
    let (code, out, _) = themes(config.path(), &[]);
    assert_eq!(code, Some(0));
    assert_eq!(out.matches("skipped: ").count(), 2, "{out}");
    // No user folder: the built-ins, all usable.
    let empty = tempfile::tempdir().unwrap();
    let (code, out, _) = themes(empty.path(), &["--check"]);
    assert_eq!(code, Some(0), "{out}");
    assert!(out.contains("every theme file is usable"), "{out}");
}
