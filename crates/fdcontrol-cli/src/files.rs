//! The files of a replay: opening the controller file, the sensor CSV and the output, and
//! the output-safety rules.
//!
//! A standard stream that was closed when the process started is refused rather than read
//! or written (it would read nothing or write into nothing and succeed). An output that is
//! the input file or the controller file (by path, hard link, or stdout redirected to it) is
//! refused before anything is written: creating it would truncate that file.

use std::fs::{File, Metadata};
use std::io::{self, Read, Write};
use std::os::fd::AsFd;

use fdcontrol_file::{ControllerFile, MAX_FILE_BYTES};

use crate::error::Failure;
use crate::interrupt::Watch;
use crate::settings::Settings;
use crate::streams::StdStreams;
use crate::text;
use crate::watch::{Watched, poll_fd};

/// Name of standard input and output in messages.
pub(crate) const STDIN: &str = "<stdin>";
pub(crate) const STDOUT: &str = "<stdout>";

/// Refuses to read or write a standard stream that was closed when the process started
/// (which would read nothing or write into nothing and succeed), and to read the
/// controller and the CSV both from stdin.
pub(crate) fn check_streams(settings: &Settings, streams: StdStreams) -> Result<(), Failure> {
    let (destination, option) = match &settings.dump_controller {
        Some(dest) => (dest.as_str(), "--dump-controller"),
        None => (settings.output.as_str(), "--output"),
    };
    if destination == "-" && streams.stdout_closed {
        let why = match option {
            "--dump-controller" => {
                "the standard output is closed; give --dump-controller FILE or redirect it"
            }
            _ => "the standard output is closed; give --output FILE or redirect it",
        };
        return Err(Failure::closed(format!("writing {STDOUT}"), why));
    }
    let controller_from_stdin = settings.controller == "-";
    let csv_from_stdin = settings.dump_controller.is_none() && settings.input == "-";
    if controller_from_stdin && csv_from_stdin {
        return Err(Failure::arguments(
            "--controller - and --input - both read the standard input; give one of them a \
             file",
        ));
    }
    if (controller_from_stdin || csv_from_stdin) && streams.stdin_closed {
        return Err(Failure::closed(
            format!("reading {STDIN}"),
            "the standard input is closed",
        ));
    }
    Ok(())
}

/// The name of the input file `path` in messages (`-`: `<stdin>`).
pub(crate) fn name_of(path: &str) -> String {
    if path == "-" {
        STDIN.to_owned()
    } else {
        text::escape(path)
    }
}

/// Reads and parses the controller file at `path` (`-`: stdin), reading at most one byte
/// more than [`MAX_FILE_BYTES`].
pub(crate) fn load_controller(path: &str, watch: &Watch) -> Result<ControllerFile, Failure> {
    let name = name_of(path);
    let limit = u64::try_from(MAX_FILE_BYTES)
        .unwrap_or(u64::MAX)
        .saturating_add(1);
    let mut bytes = Vec::new();
    let read = if path == "-" {
        stdin(watch).take(limit).read_to_end(&mut bytes)
    } else {
        File::open(path).and_then(|f| f.take(limit).read_to_end(&mut bytes))
    };
    read.map_err(|e| Failure::io(format!("cannot read controller file {name}"), e))?;
    fdcontrol_file::parse_bytes(&bytes).map_err(|e| Failure::controller(&name, e))
}

/// Writes the controller file as normalised JSON to `dest` (`-`: stdout).
pub(crate) fn dump_controller(
    file: &ControllerFile,
    dest: &str,
    watch: &Watch,
) -> Result<(), Failure> {
    let (mut out, name) = open_output(dest, watch)?;
    let text = file.to_text();
    out.write_all(text.as_bytes())
        .and_then(|()| out.flush())
        .map_err(|e| Failure::writing(&name, e))
}

/// An opened input, its metadata when it is a file, and its name for messages.
pub(crate) type Input = (Box<dyn Read>, Option<Metadata>, String);

/// Opens the input (`-`: stdin); a read of it that waits ends on a signal (`watch`).
pub(crate) fn open_input(path: &str, watch: &Watch) -> Result<Input, Failure> {
    if path == "-" {
        let metadata = std_metadata(StdStream::In);
        return Ok((Box::new(stdin(watch)), metadata, STDIN.to_owned()));
    }
    let name = text::escape(path);
    let f = File::open(path).map_err(|e| Failure::io(format!("cannot open {name}"), e))?;
    let metadata = f.metadata().ok();
    Ok((Box::new(watched(f, watch)), metadata, name))
}

/// Standard input, its waits ended by a signal.
fn stdin(watch: &Watch) -> Watched<io::StdinLock<'static>> {
    let stdin = io::stdin();
    let fd = waits(&stdin).then(|| poll_fd(&stdin)).flatten();
    Watched::new(stdin.lock(), fd, watch.clone())
}

/// `f`, its waits ended by a signal (none for a regular file, which never waits).
fn watched(f: File, watch: &Watch) -> Watched<File> {
    let fd = waits(&f).then(|| poll_fd(&f)).flatten();
    Watched::new(f, fd, watch.clone())
}

/// Whether reads or writes of `f` may wait (a pipe, a terminal, a socket): it is not a
/// regular file.
fn waits(f: &impl AsFd) -> bool {
    let Ok(fd) = f.as_fd().try_clone_to_owned() else {
        return false;
    };
    File::from(fd).metadata().map_or(true, |m| !m.is_file())
}

/// Refuses an output (a file, or stdout redirected to one) that is the input (its
/// `metadata`) or the controller file: creating the output would truncate it. The same file
/// is the same canonical path or, on Unix, the same device and inode (a hard link, or a
/// redirection).
pub(crate) fn refuse_overwrite(
    settings: &Settings,
    metadata: Option<&Metadata>,
) -> Result<(), Failure> {
    let output = settings.output.as_str();
    let out_metadata = if output == "-" {
        std_metadata(StdStream::Out)
    } else {
        std::fs::metadata(output).ok()
    };
    let Some(out_metadata) = out_metadata.filter(Metadata::is_file) else {
        return Ok(()); // Not a file, or none yet.
    };
    let controller = (settings.controller != "-")
        .then(|| std::fs::metadata(&settings.controller).ok())
        .flatten();
    for (what, path, metadata) in [
        ("input", settings.input.as_str(), metadata),
        (
            "controller",
            settings.controller.as_str(),
            controller.as_ref(),
        ),
    ] {
        let Some(metadata) = metadata.filter(|m| m.is_file()) else {
            continue;
        };
        let same_path = output != "-"
            && path != "-"
            && match (std::fs::canonicalize(output), std::fs::canonicalize(path)) {
                (Ok(a), Ok(b)) => a == b,
                _ => false,
            };
        if same_path || same_inode(metadata, &out_metadata) {
            let output = match output {
                "-" => "the standard output".to_owned(),
                _ => format!("--output {}", text::escape(output)),
            };
            let path = match path {
                "-" => "(the standard input)".to_owned(),
                _ => text::escape(path),
            };
            return Err(Failure::output(format!(
                "{output} is the {what} file {path}: writing the replay would truncate it; \
                 choose another output"
            )));
        }
    }
    Ok(())
}

/// Standard input or output.
#[derive(Debug, Clone, Copy)]
enum StdStream {
    In,
    Out,
}

/// Metadata of what standard input or output is (Unix only).
#[cfg(unix)]
fn std_metadata(stream: StdStream) -> Option<Metadata> {
    use std::os::fd::AsFd;
    let fd = match stream {
        StdStream::In => io::stdin().as_fd().try_clone_to_owned(),
        StdStream::Out => io::stdout().as_fd().try_clone_to_owned(),
    };
    File::from(fd.ok()?).metadata().ok()
}

#[cfg(not(unix))]
fn std_metadata(_: StdStream) -> Option<Metadata> {
    None
}

#[cfg(unix)]
fn same_inode(a: &Metadata, b: &Metadata) -> bool {
    use std::os::unix::fs::MetadataExt;
    a.dev() == b.dev() && a.ino() == b.ino()
}

#[cfg(not(unix))]
fn same_inode(_: &Metadata, _: &Metadata) -> bool {
    false
}

/// Creates the output (`-`: stdout); returns it with its name for messages. A write of it
/// that waits ends on a signal (`watch`), after a grace.
pub(crate) fn open_output(path: &str, watch: &Watch) -> Result<(Box<dyn Write>, String), Failure> {
    if path == "-" {
        return Ok((Box::new(watched(stdout_file()?, watch)), STDOUT.to_owned()));
    }
    let name = text::escape(path);
    let f = File::create(path).map_err(|e| Failure::io(format!("cannot create {name}"), e))?;
    Ok((Box::new(watched(f, watch)), name))
}

/// Standard output as a file of its own (a duplicate of descriptor 1): its write errors
/// reach the replay, where `std::io::Stdout` would swallow a closed descriptor's.
fn stdout_file() -> Result<File, Failure> {
    let fd = io::stdout()
        .as_fd()
        .try_clone_to_owned()
        .map_err(|e| Failure::io(format!("writing {STDOUT}"), e))?;
    Ok(File::from(fd))
}
