//! scripts/cuda-check.sh --prebuilt: a pack of scripts/gpu-pack.sh runs only against the PyTorch
//! it was linked against, with that PyTorch's libraries first on the library path, the twins in
//! its Python and the pack's AsymFormer files, and a failing step does not stop the others.
//! There is no GPU here, so `nvidia-smi` is a stand-in and the pack's binaries are scripts that
//! write down how they were called; the real binaries' CUDA path needs a GPU.

use crate::common::{python, repo};
use std::os::unix::fs::PermissionsExt;
use std::path::Path;
use std::process::{Command, Output};

/// Writes an executable shell script.
fn script(path: &Path, body: &str) {
    std::fs::create_dir_all(path.parent().unwrap()).unwrap();
    std::fs::write(path, format!("#!/bin/sh\n{body}")).unwrap();
    std::fs::set_permissions(path, std::fs::Permissions::from_mode(0o755)).unwrap();
}

/// The test Python's `torch.__version__` and the folder of its LibTorch.
fn test_torch() -> (String, String) {
    let output = Command::new(python())
        .args([
            "-c",
            "import os, torch; print(torch.__version__); \
             print(os.path.join(os.path.dirname(torch.__file__), 'lib'))",
        ])
        .output()
        .unwrap();
    assert!(output.status.success(), "{output:?}");
    let text = String::from_utf8(output.stdout).unwrap();
    let mut lines = text.lines();
    (
        lines.next().unwrap().to_string(),
        lines.next().unwrap().to_string(),
    )
}

/// A pack of `files` (path in the pack, text) as scripts/gpu-pack.sh lays it out, an xz tar.
fn pack(dir: &Path, files: &[(&str, &str)]) -> std::path::PathBuf {
    let stage = dir.join("stage");
    for (name, text) in files {
        let path = stage.join(name);
        std::fs::create_dir_all(path.parent().unwrap()).unwrap();
        std::fs::write(&path, text).unwrap();
        std::fs::set_permissions(&path, std::fs::Permissions::from_mode(0o755)).unwrap();
    }
    let pack = dir.join("cotnav-gpu.tar.xz");
    let made = Command::new(python())
        .args([
            "-c",
            "import sys, tarfile; tarfile.open(sys.argv[1], 'w:xz').add(sys.argv[2], '.')",
        ])
        .arg(&pack)
        .arg(&stage)
        .status()
        .unwrap();
    assert!(made.success());
    pack
}

/// Runs `cuda-check.sh --prebuilt PACK --out OUT` and `extra` with a stand-in `nvidia-smi`
/// first on the path.
fn cuda_check(dir: &Path, pack: &Path, out: &Path, extra: &[&str]) -> Output {
    script(&dir.join("fake/nvidia-smi"), "echo 'GPU 0: a stand-in'\n");
    let path = format!(
        "{}:{}",
        dir.join("fake").display(),
        std::env::var("PATH").unwrap()
    );
    Command::new("bash")
        .arg(repo().join("scripts/cuda-check.sh"))
        .arg("--prebuilt")
        .arg(pack)
        .arg("--out")
        .arg(out)
        .args(extra)
        .env("PATH", path)
        .env("COTNAV_PYTHON", python())
        .env_remove("LD_LIBRARY_PATH")
        .output()
        .unwrap()
}

#[test]
fn a_pack_for_another_pytorch_is_refused_by_name_before_anything_runs() {
    let dir = tempfile::tempdir().unwrap();
    let ran = dir.path().join("ran");
    let stub = format!("touch {}\n", ran.display());
    let pack = pack(
        dir.path(),
        &[
            ("torch-version", "1.0.0+elsewhere\n"),
            ("commit", "abc1234\n"),
            ("bin/cotnav", &format!("#!/bin/sh\n{stub}")),
            ("bin/train", &format!("#!/bin/sh\n{stub}")),
        ],
    );
    let out = dir.path().join("out");
    let output = cuda_check(dir.path(), &pack, &out, &[]);
    let (have, _) = test_torch();
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert_eq!(output.status.code(), Some(1), "{stderr}");
    assert!(
        stderr.contains(&format!(
            "was linked against torch 1.0.0+elsewhere, but {} has torch {have}; make the pack \
             with scripts/gpu-pack.sh --torch {}",
            python().display(),
            have.split('+').next().unwrap()
        )),
        "{stderr}"
    );
    assert!(!ran.exists(), "a binary of the pack ran");
    let written: Vec<_> = std::fs::read_dir(&out)
        .unwrap()
        .map(|e| e.unwrap().file_name().into_string().unwrap())
        .collect();
    assert_eq!(written, ["gpu.txt"]);
}

#[test]
fn a_pack_runs_against_its_pytorch_and_a_failing_step_leaves_the_others_running() {
    let dir = tempfile::tempdir().unwrap();
    let log = dir.path().join("calls.txt");
    let (have, torch_lib) = test_torch();
    // Each binary writes down its arguments and the environment the check gave it; `bench
    // model` fails, and `train` writes the report where `output_dir` says.
    let record = format!(
        "echo \"$(basename \"$0\") $*\" >> {log}\n\
         echo \"LD_LIBRARY_PATH=$LD_LIBRARY_PATH\" >> {log}\n\
         echo \"COTNAV_PYTHON=$COTNAV_PYTHON\" >> {log}\n",
        log = log.display()
    );
    let cotnav = format!("{record}[ \"$2\" = model ] && exit 3\nexit 0\n");
    let train = format!(
        "{record}for a in \"$@\"; do case \"$a\" in output_dir=*) d=\"${{a#output_dir=}}\"; d=\"${{d%\\\"}}\"; d=\"${{d#\\\"}}\";; esac; done\n\
         mkdir -p \"$d/demo\" && echo 'the report' > \"$d/demo/report.md\"\n"
    );
    let pack = pack(
        dir.path(),
        &[
            ("torch-version", &format!("{have}\n")),
            ("commit", "abc1234\n"),
            ("bin/cotnav", &format!("#!/bin/sh\n{cotnav}")),
            ("bin/train", &format!("#!/bin/sh\n{train}")),
            ("asymformer/src/AsymFormer.py", ""),
        ],
    );
    let out = dir.path().join("out");
    let runs = dir.path().join("runs");
    let output = cuda_check(dir.path(), &pack, &out, &["--runs", runs.to_str().unwrap()]);
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert_eq!(output.status.code(), Some(1), "{stderr}");
    assert!(
        stderr.contains("failed: bench-model.md (their output is in"),
        "{stderr}"
    );
    let calls = std::fs::read_to_string(&log).unwrap();
    let lines: Vec<&str> = calls.lines().collect();
    assert_eq!(lines.len(), 9, "{calls}");
    // The pack is unpacked to a temporary folder, which is gone afterwards.
    let asymformer = lines[0].rsplit(' ').next().unwrap();
    assert!(asymformer.ends_with("/asymformer"), "{calls}");
    assert!(!Path::new(asymformer).exists());
    assert_eq!(
        lines[0],
        format!(
            "cotnav bench train --device cuda --size paper --height 480 --width 640 \
             --asymformer-src {asymformer}"
        )
    );
    assert_eq!(
        lines[3],
        format!(
            "cotnav bench model --backend tch --device cuda --size paper --runs 10 \
             --asymformer-src {asymformer}"
        )
    );
    assert_eq!(
        lines[6],
        format!(
            "train --config configs/demo.toml --set backend=\"tch\" --set device=\"cuda\" \
             --set output_dir=\"{}\"",
            runs.display()
        )
    );
    for call in [1, 4, 7] {
        let path = lines[call].strip_prefix("LD_LIBRARY_PATH=").unwrap();
        assert_eq!(path.split(':').next(), Some(torch_lib.as_str()), "{calls}");
        assert_eq!(
            lines[call + 1],
            format!("COTNAV_PYTHON={}", python().display())
        );
    }
    assert_eq!(
        std::fs::read_to_string(out.join("demo-report.md")).unwrap(),
        "the report\n"
    );
    let pack_txt = std::fs::read_to_string(out.join("pack.txt")).unwrap();
    assert!(
        pack_txt.starts_with(&format!(
            "prebuilt binaries of commit abc1234 against torch {have}"
        )),
        "{pack_txt}"
    );
    for name in ["gpu.txt", "bench-train.md", "bench-model.md", "demo.txt"] {
        assert!(out.join(name).exists(), "{name}");
    }
}
