//! Biovision Hierarchy (`.bvh`) motion capture: the skeleton and its frames, and the world
//! positions of every joint in a frame (forward kinematics).
//!
//! Written here rather than taken from a crate: `bvh_anim`, the one BVH crate, calls itself
//! alpha quality and has not been released in years; the format is a small grammar, and this
//! reader bounds everything a hostile file could grow (depth, joints, channels, frames).
//!
//! Rotation channels compose in the order the file lists them (`Zrotation Xrotation
//! Yrotation` is `Rz · Rx · Ry`), in degrees; offsets and positions are in the file's units
//! (the retarget only uses directions, so units do not matter).

use glam::{Mat3, Vec3};
use std::path::{Path, PathBuf};

/// An error reading a BVH file; it names the file and, where it can, the line.
#[derive(Debug, thiserror::Error)]
#[error("{path}: {problem}")]
pub struct BvhError {
    /// The file.
    pub path: PathBuf,
    /// What is wrong.
    pub problem: String,
}

/// The most joints a skeleton may have (CMU's have 31, Mixamo's about 65).
pub const MAX_JOINTS: usize = 1024;
/// The deepest nesting of joints.
pub const MAX_DEPTH: usize = 128;
/// The most frames read.
pub const MAX_FRAMES: usize = 1_000_000;

/// One channel of a joint.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Channel {
    /// A position along X, Y or Z (0, 1, 2).
    Position(usize),
    /// A rotation about X, Y or Z (0, 1, 2), degrees.
    Rotation(usize),
}

/// One joint of the skeleton.
#[derive(Debug, Clone, PartialEq)]
pub struct Joint {
    /// Its name as the file spells it.
    pub name: String,
    /// Its parent's index (`None` for a root).
    pub parent: Option<usize>,
    /// Its offset from the parent, in the parent's frame.
    pub offset: Vec3,
    /// Its channels, in the file's order.
    pub channels: Vec<Channel>,
    /// The offset of its `End Site`, if it has one.
    pub end: Option<Vec3>,
    /// Where its channels start in a frame's values.
    pub first_channel: usize,
}

/// A skeleton and its motion.
#[derive(Debug, Clone, PartialEq)]
pub struct Bvh {
    /// The joints, every parent before its children.
    pub joints: Vec<Joint>,
    /// Seconds per frame.
    pub frame_time: f32,
    /// Every frame's channel values.
    pub frames: Vec<Vec<f32>>,
}

/// Words of the file with their line numbers.
struct Words<'a> {
    words: Vec<(usize, &'a str)>,
    at: usize,
}

impl<'a> Words<'a> {
    fn next(&mut self) -> Option<(usize, &'a str)> {
        let w = self.words.get(self.at).copied();
        self.at += 1;
        w
    }

    fn line(&self) -> usize {
        self.words.get(self.at.min(self.words.len().saturating_sub(1))).map_or(0, |w| w.0)
    }
}

impl Bvh {
    /// Reads a BVH file.
    pub fn load(path: &Path) -> Result<Self, BvhError> {
        let text = std::fs::read_to_string(path).map_err(|e| BvhError {
            path: path.to_path_buf(),
            problem: format!("cannot read: {e}"),
        })?;
        Self::parse(path, &text)
    }

    /// Parses BVH text; `path` names it in errors.
    pub fn parse(path: &Path, text: &str) -> Result<Self, BvhError> {
        let err = |problem: String| BvhError { path: path.to_path_buf(), problem };
        let words: Vec<(usize, &str)> = text
            .lines()
            .enumerate()
            .flat_map(|(i, l)| l.split_whitespace().map(move |w| (i + 1, w)))
            .collect();
        let mut w = Words { words, at: 0 };
        match w.next() {
            Some((_, h)) if h.eq_ignore_ascii_case("HIERARCHY") => {}
            _ => return Err(err("not a BVH file: it does not start with HIERARCHY".into())),
        }
        let mut joints: Vec<Joint> = Vec::new();
        let mut channels = 0usize;
        // (parent, depth) of the joint whose block is open
        let mut stack: Vec<usize> = Vec::new();
        loop {
            let Some((line, word)) = w.next() else {
                return Err(err("the file ends inside the hierarchy (no MOTION section)".into()));
            };
            match word {
                "ROOT" | "JOINT" => {
                    if word == "ROOT" && !stack.is_empty() {
                        return Err(err(format!("line {line}: ROOT inside another joint")));
                    }
                    if word == "JOINT" && stack.is_empty() {
                        return Err(err(format!("line {line}: JOINT outside any ROOT")));
                    }
                    if joints.len() >= MAX_JOINTS || stack.len() >= MAX_DEPTH {
                        return Err(err(format!(
                            "line {line}: more than {MAX_JOINTS} joints or deeper than \
                             {MAX_DEPTH} levels"
                        )));
                    }
                    let name = match w.next() {
                        Some((_, n)) if n != "{" => n.to_string(),
                        _ => return Err(err(format!("line {line}: {word} has no name"))),
                    };
                    expect(&mut w, "{", path)?;
                    let offset = offset(&mut w, path)?;
                    let list = channel_list(&mut w, path, &name)?;
                    joints.push(Joint {
                        name,
                        parent: stack.last().copied(),
                        offset,
                        first_channel: channels,
                        channels: list,
                        end: None,
                    });
                    channels += joints.last().map_or(0, |j| j.channels.len());
                    stack.push(joints.len() - 1);
                }
                "End" => {
                    match w.next() {
                        Some((_, s)) if s.eq_ignore_ascii_case("Site") => {}
                        _ => return Err(err(format!("line {line}: `End` without `Site`"))),
                    }
                    let Some(&owner) = stack.last() else {
                        return Err(err(format!("line {line}: End Site outside any joint")));
                    };
                    expect(&mut w, "{", path)?;
                    let o = offset(&mut w, path)?;
                    expect(&mut w, "}", path)?;
                    joints[owner].end = Some(o);
                }
                "}" => {
                    if stack.pop().is_none() {
                        return Err(err(format!("line {line}: `}}` closes nothing")));
                    }
                }
                "MOTION" => {
                    if !stack.is_empty() {
                        return Err(err(format!("line {line}: MOTION inside an open joint")));
                    }
                    break;
                }
                other => {
                    return Err(err(format!("line {line}: unexpected `{other}` in the hierarchy")));
                }
            }
        }
        if joints.is_empty() {
            return Err(err("the hierarchy has no joints".into()));
        }
        let count = labelled_number(&mut w, path, "Frames:")?;
        if !(count >= 0.0 && count.fract() == 0.0 && count as usize <= MAX_FRAMES) {
            return Err(err(format!("Frames: {count} is not a count of 0..={MAX_FRAMES}")));
        }
        let count = count as usize;
        match (w.next(), w.next()) {
            (Some((_, a)), Some((_, b))) if a == "Frame" && b == "Time:" => {}
            _ => return Err(err(format!("line {}: `Frame Time:` expected", w.line()))),
        }
        let frame_time = number(&mut w, path)?;
        if !(frame_time.is_finite() && frame_time > 0.0) {
            return Err(err(format!("Frame Time {frame_time} is not a positive number")));
        }
        let mut frames = Vec::with_capacity(count.min(100_000));
        for f in 0..count {
            let mut values = Vec::with_capacity(channels);
            for c in 0..channels {
                let Some((line, word)) = w.next() else {
                    return Err(err(format!(
                        "the file ends in frame {f} of {count} (channel {c} of {channels}): \
                         truncated?"
                    )));
                };
                let v: f32 = word.parse().map_err(|_| {
                    err(format!("line {line}: `{word}` in frame {f} is not a number"))
                })?;
                if !v.is_finite() {
                    return Err(err(format!("line {line}: frame {f} holds {word}")));
                }
                values.push(v);
            }
            frames.push(values);
        }
        if let Some((line, word)) = w.next() {
            return Err(err(format!(
                "line {line}: `{word}` after the {count} frames the header announces"
            )));
        }
        Ok(Bvh { joints, frame_time, frames })
    }

    /// The index of the joint with this name.
    pub fn joint(&self, name: &str) -> Option<usize> {
        self.joints.iter().position(|j| j.name == name)
    }

    /// The world position of every joint in frame `frame`, and of every end site (`None` for
    /// joints without one).
    pub fn positions(&self, frame: usize) -> Option<(Vec<Vec3>, Vec<Option<Vec3>>)> {
        let values = self.frames.get(frame)?;
        let mut rot: Vec<Mat3> = Vec::with_capacity(self.joints.len());
        let mut pos: Vec<Vec3> = Vec::with_capacity(self.joints.len());
        let mut ends = Vec::with_capacity(self.joints.len());
        for j in &self.joints {
            let mut local = j.offset;
            let mut r = Mat3::IDENTITY;
            for (k, c) in j.channels.iter().enumerate() {
                let v = values[j.first_channel + k];
                match *c {
                    Channel::Position(a) => local[a] += v,
                    Channel::Rotation(a) => {
                        let angle = v.to_radians();
                        r *= match a {
                            0 => Mat3::from_rotation_x(angle),
                            1 => Mat3::from_rotation_y(angle),
                            _ => Mat3::from_rotation_z(angle),
                        };
                    }
                }
            }
            let (g, p) = match j.parent {
                Some(p) => (rot[p] * r, pos[p] + rot[p] * local),
                None => (r, local),
            };
            ends.push(j.end.map(|e| p + g * e));
            rot.push(g);
            pos.push(p);
        }
        Some((pos, ends))
    }
}

fn expect(w: &mut Words, token: &str, path: &Path) -> Result<(), BvhError> {
    match w.next() {
        Some((_, t)) if t == token => Ok(()),
        Some((line, t)) => Err(BvhError {
            path: path.to_path_buf(),
            problem: format!("line {line}: `{token}` expected, found `{t}`"),
        }),
        None => Err(BvhError {
            path: path.to_path_buf(),
            problem: format!("the file ends where `{token}` was expected"),
        }),
    }
}

fn number(w: &mut Words, path: &Path) -> Result<f32, BvhError> {
    let line = w.line();
    let Some((line, word)) = w.next() else {
        return Err(BvhError {
            path: path.to_path_buf(),
            problem: format!("line {line}: the file ends where a number was expected"),
        });
    };
    let v: f32 = word.parse().map_err(|_| BvhError {
        path: path.to_path_buf(),
        problem: format!("line {line}: `{word}` is not a number"),
    })?;
    if v.is_finite() {
        Ok(v)
    } else {
        Err(BvhError { path: path.to_path_buf(), problem: format!("line {line}: {word}") })
    }
}

fn labelled_number(w: &mut Words, path: &Path, label: &str) -> Result<f32, BvhError> {
    match w.next() {
        Some((_, l)) if l == label => number(w, path),
        other => Err(BvhError {
            path: path.to_path_buf(),
            problem: format!(
                "line {}: `{label}` expected after MOTION",
                other.map_or(w.line(), |o| o.0)
            ),
        }),
    }
}

fn offset(w: &mut Words, path: &Path) -> Result<Vec3, BvhError> {
    expect(w, "OFFSET", path)?;
    Ok(Vec3::new(number(w, path)?, number(w, path)?, number(w, path)?))
}

fn channel_list(w: &mut Words, path: &Path, joint: &str) -> Result<Vec<Channel>, BvhError> {
    expect(w, "CHANNELS", path)?;
    let n = number(w, path)?;
    if !(0.0..=6.0).contains(&n) || n.fract() != 0.0 {
        return Err(BvhError {
            path: path.to_path_buf(),
            problem: format!("joint {joint}: {n} channels (0 to 6 allowed)"),
        });
    }
    (0..n as usize)
        .map(|_| {
            let (line, word) = w.next().unwrap_or((0, ""));
            let axis = match word.chars().next().map(|c| c.to_ascii_uppercase()) {
                Some('X') => 0,
                Some('Y') => 1,
                Some('Z') => 2,
                _ => usize::MAX,
            };
            let lower = word.to_ascii_lowercase();
            match (axis, &lower[lower.len().min(1)..]) {
                (a, "position") if a < 3 => Ok(Channel::Position(a)),
                (a, "rotation") if a < 3 => Ok(Channel::Rotation(a)),
                _ => Err(BvhError {
                    path: path.to_path_buf(),
                    problem: format!("line {line}: joint {joint}: unknown channel `{word}`"),
                }),
            }
        })
        .collect()
}
