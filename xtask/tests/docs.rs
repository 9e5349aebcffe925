//! The commands the documentation shows, parsed by the command line: a renamed flag or
//! subcommand, a value it no longer takes, or a config, suite or model the docs name that is
//! not in the repository fails `cargo test`. The README's own code blocks also run, in short
//! variants (two episodes, two training steps, outputs in a scratch folder), in CI.

use clap::Parser;
use std::path::Path;
use xtask::Cli;

/// The documents whose commands a user copies.
const DOCUMENTS: [&str; 5] = [
    "README.md",
    "docs/commands.md",
    "docs/ladder.md",
    "python/README.md",
    "checkpoints/README.md",
];

/// Flags whose value is a file or folder a command writes, so need not exist yet.
const OUTPUT_FLAGS: [&str; 3] = ["--out", "--out-dir", "--gif"];

/// Folders of the repository whose files the docs refer to by path.
const REPOSITORY_FOLDERS: [&str; 3] = ["configs/", "datasets/", "checkpoints/unet"];

/// One command as a document shows it.
#[derive(Debug)]
struct Documented {
    /// `FILE:LINE`.
    place: String,
    /// The shell words after `cargo xtask`, placeholders (`N`, `RUN/checkpoint`) as written.
    words: Vec<String>,
    /// Whether it stands in a code block (a command to copy) rather than in prose.
    in_block: bool,
}

impl Documented {
    /// The words as the parser is given them: a placeholder stands for a value, here `1` (a
    /// number, and a name).
    fn parsed(&self) -> Vec<String> {
        let one = |w: &String| {
            if is_placeholder(w) {
                "1".to_owned()
            } else {
                w.clone()
            }
        };
        self.words.iter().map(one).collect()
    }
}

/// A word in capitals (`N`, `RUN`, `RUN1`, `STEP`): a placeholder for a value.
fn is_placeholder(word: &str) -> bool {
    word.chars().any(|c| c.is_ascii_uppercase())
        && word
            .chars()
            .all(|c| c.is_ascii_uppercase() || c.is_ascii_digit() || c == '_')
}

/// Every `cargo xtask ...` of `text`: in code blocks, a line from `cargo xtask` to a
/// comment, a backtick or its end; in prose, an inline code span (which may run over a line
/// break). `cargo xtask-cuda` and `xtask-wgpu` lines need features `cargo test` lacks and are
/// left out.
fn commands_of(file: &str, text: &str) -> Vec<Documented> {
    let mut found = Vec::new();
    let mut in_block = false;
    let lines: Vec<&str> = text.lines().collect();
    let mut k = 0;
    while k < lines.len() {
        let line = lines[k];
        let place = format!("{file}:{}", k + 1);
        if line.trim_start().starts_with("```") {
            in_block = !in_block;
            k += 1;
            continue;
        }
        if in_block {
            if let Some(at) = line.find("cargo xtask ") {
                let mut command = line[at..].split('`').next().unwrap_or("").to_owned();
                // A continued line (`\` at its end) goes on below.
                while command.trim_end().ends_with('\\') && k + 1 < lines.len() {
                    command = command.trim_end().trim_end_matches('\\').to_owned();
                    k += 1;
                    command.push(' ');
                    command.push_str(lines[k].trim());
                }
                found.push((place, split(strip_comment(&command)), true));
            }
        } else {
            // Inline spans: join the paragraph's next line, as markdown does.
            let joined = match lines.get(k + 1) {
                Some(next) if !next.trim().is_empty() && !next.trim_start().starts_with("```") => {
                    format!("{line} {}", next.trim())
                }
                _ => line.to_owned(),
            };
            let mut rest = line;
            let mut offset = 0;
            while let Some(at) = rest.find("`cargo xtask ") {
                let start = offset + at + 1;
                if let Some(len) = joined[start..].find('`') {
                    found.push((place.clone(), split(&joined[start..start + len]), false));
                }
                offset = start;
                rest = &line[start..];
            }
        }
        k += 1;
    }
    // `cargo xtask COMMAND --help` names every subcommand at once: no command to parse.
    found
        .into_iter()
        .filter(|(_, w, _)| w.len() > 2 && w[0] == "cargo" && w[1] == "xtask" && !is_placeholder(&w[2]))
        .map(|(place, words, in_block)| Documented {
            place,
            words: words[2..].to_vec(),
            in_block,
        })
        .collect()
}

/// The command without a trailing shell comment (`#` after a blank).
fn strip_comment(command: &str) -> &str {
    match command.find(" #") {
        Some(at) => &command[..at],
        None => command,
    }
}

/// Shell words: split at blanks, quotes kept together and removed.
fn split(command: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut word = String::new();
    let mut quote = None;
    for c in command.chars() {
        match (quote, c) {
            (None, '\'' | '"') => quote = Some(c),
            (Some(q), c) if c == q => quote = None,
            (None, c) if c.is_whitespace() => {
                if !word.is_empty() {
                    out.push(std::mem::take(&mut word));
                }
            }
            (_, c) => word.push(c),
        }
    }
    if !word.is_empty() {
        out.push(word);
    }
    out
}

/// The repository's root (xtask's parent).
fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("xtask lies in the workspace")
}

/// All documented commands of [`DOCUMENTS`].
fn documented() -> Vec<Documented> {
    DOCUMENTS
        .iter()
        .flat_map(|file| {
            let text = std::fs::read_to_string(root().join(file)).unwrap_or_else(|e| panic!("{file}: {e}"));
            commands_of(file, &text)
        })
        .collect()
}

#[test]
fn every_documented_command_parses() {
    let commands = documented();
    assert!(
        commands.len() >= 40,
        "only {} documented commands found",
        commands.len()
    );
    let mut failures = Vec::new();
    for d in &commands {
        let argv = std::iter::once("cargo-xtask".to_owned()).chain(d.parsed());
        if let Err(e) = Cli::try_parse_from(argv) {
            let first = e.to_string().lines().next().unwrap_or("").to_owned();
            failures.push(format!("{}: `{}`: {first}", d.place, d.words.join(" ")));
        }
    }
    assert!(
        failures.is_empty(),
        "documented commands this command line refuses:\n{}",
        failures.join("\n")
    );
}

#[test]
fn every_file_a_documented_command_reads_exists() {
    let mut missing = Vec::new();
    for d in documented() {
        for (k, word) in d.words.iter().enumerate() {
            let written = k > 0 && OUTPUT_FLAGS.contains(&d.words[k - 1].as_str());
            // `--flag=value` and comma lists: every path among them.
            let value = word.rsplit('=').next().unwrap_or(word);
            for path in value.split(',') {
                if !written
                    && REPOSITORY_FOLDERS.iter().any(|f| path.starts_with(f))
                    && !root().join(path).exists()
                {
                    missing.push(format!("{}: {path}", d.place));
                }
            }
        }
    }
    assert!(
        missing.is_empty(),
        "documented files missing from the repository:\n{}",
        missing.join("\n")
    );
}

/// The words of a documented command made short and kept out of the repository's folders:
/// `--episodes 2` for the commands that run episodes, two steps of two samples on one label
/// worker for `train`, its kept averages at step 2 (`--steps 4` to resume one), every output and every run folder a
/// placeholder or `results/` names moved under `scratch`.
fn short_variant(words: &[String], scratch: &Path) -> Vec<String> {
    let sub = words[0].as_str();
    let moved = |w: &str| {
        if w.starts_with("results/") || is_placeholder(w.split('/').next().unwrap_or("")) {
            scratch.join(w).display().to_string()
        } else {
            w.to_owned()
        }
    };
    let mut out = vec![sub.to_owned()];
    let mut k = 1;
    while k < words.len() {
        let flag = words[k].as_str();
        if matches!(flag, "--episodes" | "--steps") {
            k += 2;
            continue;
        }
        out.push(flag.to_owned());
        if flag.starts_with("--") && k + 1 < words.len() && !words[k + 1].starts_with("--") {
            out.push(moved(&words[k + 1]));
            k += 1;
        }
        k += 1;
    }
    let (has_out_dir, resumes) = (
        out.iter().any(|w| w == "--out-dir"),
        out.iter().any(|w| w == "--resume"),
    );
    match sub {
        "eval" | "sweep" | "curve" => {
            out.extend(["--episodes".into(), "2".into()]);
            if !has_out_dir {
                out.extend(["--out-dir".into(), scratch.join(sub).display().to_string()]);
            }
        }
        "train" if resumes => out.extend(["--steps".into(), "4".into()]),
        "train" => {
            let short = [
                "--steps",
                "2",
                "--batch",
                "2",
                "--workers",
                "1",
                "--keep-averages",
                "2",
            ];
            out.extend(short.map(String::from));
        }
        _ => {}
    }
    out
}

/// About 80 s on 2 cores (three short training runs and two model loads), so it is left out
/// of `cargo test` and run by CI on its own: `cargo test --release -p xtask --test docs --
/// --ignored`.
#[test]
#[ignore = "80 s: CI runs it on its own (.ci/run)"]
fn the_readmes_commands_run_in_short_variants() {
    let text = std::fs::read_to_string(root().join("README.md")).unwrap();
    let scratch = std::env::temp_dir().join(format!("gridnav-docs-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&scratch);
    std::fs::create_dir_all(&scratch).unwrap();
    let mut ran = 0;
    for d in commands_of("README.md", &text).into_iter().filter(|d| d.in_block) {
        let args = short_variant(&d.words, &scratch);
        let started = std::time::Instant::now();
        let out = std::process::Command::new(env!("CARGO_BIN_EXE_xtask"))
            .args(&args)
            .current_dir(root())
            .output()
            .expect("the binary runs");
        assert!(
            out.status.success(),
            "{}: `{}` as `xtask {}` failed: {}",
            d.place,
            d.words.join(" "),
            args.join(" "),
            String::from_utf8_lossy(&out.stderr)
        );
        eprintln!(
            "{:.1} s: xtask {}",
            started.elapsed().as_secs_f64(),
            args.join(" ")
        );
        ran += 1;
    }
    assert!(ran >= 5, "only {ran} README commands ran");
    let _ = std::fs::remove_dir_all(&scratch);
}

/// The extraction itself: code-block lines with comments and continuations, inline spans
/// over a line break, quotes.
#[test]
fn commands_are_found_in_blocks_and_prose() {
    let text = "Run `cargo xtask eval\n--episodes N` now, `cargo xtask COMMAND --help`.\n\n```\ncargo xtask map --seed 7   # a map\n\
                X=1 cargo xtask eval --policies 'nn,oracle' \\\n    --json\ncargo xtask-cuda bench unet\n```\n";
    let found: Vec<String> = commands_of("f", text)
        .iter()
        .map(|d| d.parsed().join(" "))
        .collect();
    assert_eq!(
        found,
        [
            "eval --episodes 1",
            "map --seed 7",
            "eval --policies nn,oracle --json"
        ]
    );
}
