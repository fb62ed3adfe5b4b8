//! The documentation a user starts from: every file README.md and the docs link to exists.

mod common;

use std::path::Path;

/// The relative link targets of a Markdown text, without anchors.
fn links(text: &str) -> Vec<String> {
    text.match_indices("](")
        .filter_map(|(at, _)| {
            let rest = &text[at + 2..];
            let target = &rest[..rest.find(')')?];
            let target = target.split('#').next().unwrap_or("");
            (!target.is_empty() && !target.contains("://")).then(|| target.to_string())
        })
        .collect()
}

#[test]
fn every_linked_file_exists() {
    let mut documents = vec![
        common::repo_path("README.md"),
        common::repo_path("CHANGELOG.md"),
    ];
    for entry in std::fs::read_dir(common::repo_path("docs")).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_some_and(|e| e == "md") {
            documents.push(path);
        }
    }
    for document in documents {
        let text = std::fs::read_to_string(&document).unwrap();
        let folder = document.parent().unwrap_or(Path::new("."));
        for target in links(&text) {
            assert!(
                folder.join(&target).exists(),
                "{} links to {target}, which does not exist",
                document.display()
            );
        }
    }
}

#[test]
fn the_readme_gives_the_commands_ci_runs() {
    let readme = std::fs::read_to_string(common::repo_path("README.md")).unwrap();
    let ci = std::fs::read_to_string(common::repo_path(".ci/run")).unwrap();
    assert!(ci.contains("cargo test --release"));
    for command in [
        "cargo install --path .",
        "cargo test --release",
        "itsdem simulate",
    ] {
        assert!(readme.contains(command), "README.md lacks {command:?}");
    }
}
