//! The allowed-collision matrix (ACM): which pairs of links (or of a link and an environment
//! object) are never checked, with MoveIt's reasons; adjacency; reading and writing SRDF
//! `<disable_collisions>` files.

use std::collections::{BTreeMap, BTreeSet};
use std::fmt::Write as _;
use std::path::Path;

use ikseed_kinematics::{LinkId, Model};

use crate::error::CollisionError;

/// Why a pair is not checked, in MoveIt Setup Assistant's words (the SRDF `reason` attribute).
#[derive(Clone, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Reason {
    /// The links are joined by a joint (directly or through links without geometry).
    Adjacent,
    /// The pair collided in none of the sampled states.
    Never,
    /// The pair collided in (nearly) all of the sampled states.
    Always,
    /// The pair collides in the default configuration.
    Default,
    /// The user disabled it.
    User,
    /// Any other reason string read from a file.
    Other(String),
}

impl Reason {
    /// The SRDF spelling.
    pub fn as_str(&self) -> &str {
        match self {
            Reason::Adjacent => "Adjacent",
            Reason::Never => "Never",
            Reason::Always => "Always",
            Reason::Default => "Default",
            Reason::User => "User",
            Reason::Other(s) => s,
        }
    }

    /// Parses the SRDF spelling (case-sensitive, as MoveIt writes it); anything else is kept as
    /// [`Reason::Other`].
    pub fn parse(s: &str) -> Reason {
        match s {
            "Adjacent" => Reason::Adjacent,
            "Never" => Reason::Never,
            "Always" => Reason::Always,
            "Default" => Reason::Default,
            "User" => Reason::User,
            other => Reason::Other(other.to_string()),
        }
    }
}

/// What the matrix says about one pair.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Entry {
    /// The pair is not checked, for this reason.
    Allowed(Reason),
    /// The pair is checked even if one of its members is allowed to touch everything (SRDF
    /// `<enable_collisions>`).
    Enforced,
}

/// An allowed-collision matrix over names (links and environment objects).
///
/// A pair is *allowed* (never checked) when it has an [`Entry::Allowed`], or when it has no
/// entry and one of its two names is allowed to touch everything ([`Self::allow_all`], SRDF
/// `<disable_default_collisions link="..."/>`). An [`Entry::Enforced`] pair is always checked.
/// Pairs are unordered: `(a, b)` and `(b, a)` are the same pair.
///
/// Adjacent links are never checked by a [`CollisionChecker`](crate::CollisionChecker) whatever
/// the matrix says (MoveIt's Setup Assistant writes them into every SRDF; the checker applies
/// them itself so that a hand-written SRDF cannot forget them).
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct AllowedCollisionMatrix {
    pairs: BTreeMap<(String, String), Entry>,
    all: BTreeSet<String>,
}

fn key(a: &str, b: &str) -> (String, String) {
    if a <= b { (a.to_string(), b.to_string()) } else { (b.to_string(), a.to_string()) }
}

impl AllowedCollisionMatrix {
    /// An empty matrix: every pair is checked (except adjacent links).
    pub fn new() -> Self {
        Self::default()
    }

    /// Allows the pair `(a, b)` for `reason` (replacing any entry it had).
    pub fn allow(&mut self, a: &str, b: &str, reason: Reason) {
        self.pairs.insert(key(a, b), Entry::Allowed(reason));
    }

    /// Forces the pair `(a, b)` to be checked, even if `a` or `b` is allowed to touch everything.
    pub fn enforce(&mut self, a: &str, b: &str) {
        self.pairs.insert(key(a, b), Entry::Enforced);
    }

    /// Removes the pair's entry (it then follows [`Self::allow_all`]).
    pub fn remove(&mut self, a: &str, b: &str) -> Option<Entry> {
        self.pairs.remove(&key(a, b))
    }

    /// Lets `name` touch everything that has no explicit entry with it.
    pub fn allow_all(&mut self, name: &str) {
        self.all.insert(name.to_string());
    }

    /// The explicit entry of a pair, if any.
    pub fn entry(&self, a: &str, b: &str) -> Option<&Entry> {
        self.pairs.get(&key(a, b))
    }

    /// True when the pair is not checked (see the type's documentation for the rule).
    pub fn is_allowed(&self, a: &str, b: &str) -> bool {
        match self.pairs.get(&key(a, b)) {
            Some(Entry::Allowed(_)) => true,
            Some(Entry::Enforced) => false,
            None => self.all.contains(a) || self.all.contains(b),
        }
    }

    /// The explicit entries, sorted by pair: `(first, second, entry)` with `first <= second`.
    pub fn entries(&self) -> impl Iterator<Item = (&str, &str, &Entry)> + '_ {
        self.pairs.iter().map(|((a, b), e)| (a.as_str(), b.as_str(), e))
    }

    /// The allowed pairs with their reasons, sorted by pair.
    pub fn allowed_pairs(&self) -> impl Iterator<Item = (&str, &str, &Reason)> + '_ {
        self.pairs.iter().filter_map(|((a, b), e)| match e {
            Entry::Allowed(r) => Some((a.as_str(), b.as_str(), r)),
            Entry::Enforced => None,
        })
    }

    /// The names allowed to touch everything.
    pub fn allowed_all(&self) -> impl Iterator<Item = &str> + '_ {
        self.all.iter().map(String::as_str)
    }

    /// The number of explicit entries.
    pub fn len(&self) -> usize {
        self.pairs.len()
    }

    /// True when the matrix has no entry and no allow-all name.
    pub fn is_empty(&self) -> bool {
        self.pairs.is_empty() && self.all.is_empty()
    }

    /// Adds every entry of `other` (its entries win) and its allow-all names.
    pub fn merge(&mut self, other: &AllowedCollisionMatrix) {
        for (k, e) in &other.pairs {
            self.pairs.insert(k.clone(), e.clone());
        }
        self.all.extend(other.all.iter().cloned());
    }

    /// The adjacent link pairs of a model, allowed with [`Reason::Adjacent`].
    /// See [`adjacent_links`] for the rule.
    pub fn adjacent(model: &Model) -> Self {
        let mut acm = Self::new();
        for (a, b) in adjacent_links(model) {
            acm.allow(&model.link(a).name, &model.link(b).name, Reason::Adjacent);
        }
        acm
    }

    /// Reads the `<disable_collisions>`, `<enable_collisions>` and `<disable_default_collisions>`
    /// elements of an SRDF file; every other element is ignored. A pair must name two different
    /// links; errors name the file, line and column. What MoveIt (and Pinocchio) tolerate is
    /// read leniently and its warnings are dropped: see [`Self::from_srdf_file_with`].
    pub fn from_srdf_file(path: impl AsRef<Path>, model: &Model) -> Result<Self, CollisionError> {
        Self::from_srdf_file_with(path, model, false).map(|(acm, _)| acm)
    }

    /// Parses SRDF text (see [`Self::from_srdf_file`]); `path` names the source in errors.
    pub fn from_srdf_str(text: &str, path: impl AsRef<Path>, model: &Model) -> Result<Self, CollisionError> {
        Self::from_srdf_str_with(text, path, model, false).map(|(acm, _)| acm)
    }

    /// Reads an SRDF file as [`Self::from_srdf_file`] does, and returns its warnings, each
    /// `PATH:LINE:COLUMN: ...`, in file order. What MoveIt reads with a logged error, and
    /// Pinocchio too, is a warning, or an error with `strict`:
    /// - a root `name` that is not the model's robot name (MoveIt logs "Semantic description is
    ///   not specified for the same robot as the URDF" and goes on): the entries are read;
    /// - an entry naming a link the model does not have (an SRDF of the whole robot on a URDF of
    ///   a part of it, as example-robot-data's TALOS arm): the entry is skipped, one warning per
    ///   unknown link.
    pub fn from_srdf_file_with(
        path: impl AsRef<Path>,
        model: &Model,
        strict: bool,
    ) -> Result<(Self, Vec<String>), CollisionError> {
        let path = path.as_ref();
        let text =
            ikseed_fs::read_text(path).map_err(|error| CollisionError::Io { path: path.to_path_buf(), error })?;
        Self::from_srdf_str_with(&text, path, model, strict)
    }

    /// Parses SRDF text as [`Self::from_srdf_file_with`] does; `path` names the source in errors
    /// and warnings.
    pub fn from_srdf_str_with(
        text: &str,
        path: impl AsRef<Path>,
        model: &Model,
        strict: bool,
    ) -> Result<(Self, Vec<String>), CollisionError> {
        let path = path.as_ref().to_path_buf();
        ikseed_fs::xml::check_depth(text, ikseed_fs::xml::MAX_XML_DEPTH).map_err(|e| CollisionError::Srdf {
            path: path.clone(),
            line: e.line as u32,
            column: 1,
            message: e.to_string(),
        })?;
        let doc = roxmltree::Document::parse(text).map_err(|e| {
            let pos = e.pos();
            CollisionError::Srdf { path: path.clone(), line: pos.row, column: pos.col, message: e.to_string() }
        })?;
        let root = doc.root_element();
        let at = |node: roxmltree::Node<'_, '_>| doc.text_pos_at(node.range().start);
        if root.tag_name().name() != "robot" {
            let pos = at(root);
            return Err(CollisionError::Srdf {
                path,
                line: pos.row,
                column: pos.col,
                message: format!("the root element is <{}>, expected <robot>", root.tag_name().name()),
            });
        }
        let mut warnings = Vec::new();
        if let Some(name) = root.attribute("name")
            && name != model.name()
        {
            let pos = at(root);
            let message = format!("the SRDF describes robot '{name}', but the URDF is robot '{}'", model.name());
            if strict {
                return Err(CollisionError::Srdf { path, line: pos.row, column: pos.col, message });
            }
            warnings.push(format!(
                "{}:{}:{}: {message}: its entries are read anyway",
                path.display(),
                pos.row,
                pos.col
            ));
        }
        // Unknown links, skipped: each with where it first appears and how many entries name it.
        let mut unknown: Vec<(String, roxmltree::TextPos, usize)> = Vec::new();
        let mut acm = Self::new();
        for node in root.children().filter(|n| n.is_element()) {
            let tag = node.tag_name().name();
            if !matches!(tag, "disable_collisions" | "enable_collisions" | "disable_default_collisions") {
                continue;
            }
            let pos = at(node);
            let attr = |name: &str| {
                node.attribute(name).ok_or_else(|| CollisionError::Srdf {
                    path: path.clone(),
                    line: pos.row,
                    column: pos.col,
                    message: format!("<{tag}> lacks the attribute '{name}'"),
                })
            };
            let names: Vec<&str> = if tag == "disable_default_collisions" {
                vec![attr("link")?]
            } else {
                vec![attr("link1")?, attr("link2")?]
            };
            let mut skip = false;
            for (k, l) in names.iter().enumerate() {
                if model.link_id(l).is_ok() || names[..k].contains(l) {
                    continue;
                }
                if strict {
                    return Err(CollisionError::SrdfUnknownLink {
                        path: path.clone(),
                        line: pos.row,
                        column: pos.col,
                        link: l.to_string(),
                        robot: model.name().to_string(),
                    });
                }
                match unknown.iter_mut().find(|(name, _, _)| name == l) {
                    Some((_, _, count)) => *count += 1,
                    None => unknown.push((l.to_string(), pos, 1)),
                }
                skip = true;
            }
            if skip {
                continue;
            }
            match names.as_slice() {
                [a, b] if a == b => {
                    return Err(CollisionError::Srdf {
                        path: path.clone(),
                        line: pos.row,
                        column: pos.col,
                        message: format!("<{tag}> names link '{a}' twice: a link is never checked against itself"),
                    });
                }
                [a, b] if tag == "disable_collisions" => {
                    let reason = node.attribute("reason").map(Reason::parse).unwrap_or(Reason::User);
                    acm.allow(a, b, reason);
                }
                [a, b] => acm.enforce(a, b),
                [l] => acm.allow_all(l),
                _ => {}
            }
        }
        for (link, pos, count) in unknown {
            let entries = if count == 1 {
                "the entry naming it is".to_string()
            } else {
                format!("the {count} entries naming it are")
            };
            warnings.push(format!(
                "{}:{}:{}: the robot '{}' has no link '{link}': {entries} ignored",
                path.display(),
                pos.row,
                pos.col,
                model.name()
            ));
        }
        Ok((acm, warnings))
    }

    /// The matrix as an SRDF document for robot `robot_name`: one `<disable_collisions>` per
    /// allowed pair (sorted), `<enable_collisions>` per enforced pair and
    /// `<disable_default_collisions>` per allow-all name. MoveIt reads it as it is.
    pub fn to_srdf(&self, robot_name: &str) -> String {
        let mut s = String::new();
        s.push_str("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n");
        s.push_str("<!-- Allowed-collision matrix written by ikseed-collision. -->\n");
        let _ = writeln!(s, "<robot name=\"{}\">", xml_escape(robot_name));
        for name in &self.all {
            let _ = writeln!(s, "  <disable_default_collisions link=\"{}\"/>", xml_escape(name));
        }
        for ((a, b), e) in &self.pairs {
            match e {
                Entry::Allowed(r) => {
                    let _ = writeln!(
                        s,
                        "  <disable_collisions link1=\"{}\" link2=\"{}\" reason=\"{}\"/>",
                        xml_escape(a),
                        xml_escape(b),
                        xml_escape(r.as_str())
                    );
                }
                Entry::Enforced => {
                    let _ =
                        writeln!(s, "  <enable_collisions link1=\"{}\" link2=\"{}\"/>", xml_escape(a), xml_escape(b));
                }
            }
        }
        s.push_str("</robot>\n");
        s
    }

    /// Writes [`Self::to_srdf`] to `path` atomically (a temporary file beside it, then a rename).
    pub fn write_srdf(&self, path: impl AsRef<Path>, robot_name: &str) -> Result<(), CollisionError> {
        write_atomic(path.as_ref(), self.to_srdf(robot_name).as_bytes())
    }
}

fn xml_escape(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&apos;"),
            c => out.push(c),
        }
    }
    out
}

/// Writes `bytes` to `path` atomically ([`ikseed_fs::write_atomic`]).
pub(crate) fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), CollisionError> {
    ikseed_fs::write_atomic(path, bytes).map_err(|e| CollisionError::Io { path: e.path, error: e.error })
}

/// The adjacent link pairs of a model, each once with the smaller id first, sorted.
///
/// As in MoveIt's Setup Assistant: two links are adjacent when a joint joins them, and a link
/// without collision geometry joins its neighbours: every two links joined to it are adjacent,
/// repeatedly, so a chain of geometry-less links (a virtual base, `hip_center`, a wrist-centre
/// frame) makes the links at its two ends adjacent. Only pairs in which both links have geometry
/// are returned (the others can never collide).
pub fn adjacent_links(model: &Model) -> Vec<(LinkId, LinkId)> {
    let n = model.links().len();
    let mut adj: Vec<BTreeSet<usize>> = vec![BTreeSet::new(); n];
    for j in model.joints() {
        let (p, c) = (j.parent.index(), j.child.index());
        adj[p].insert(c);
        adj[c].insert(p);
    }
    let has_geometry = |i: usize| !model.links()[i].collisions.is_empty();
    let mut changed = true;
    while changed {
        changed = false;
        for l in 0..n {
            if has_geometry(l) {
                continue;
            }
            let nb: Vec<usize> = adj[l].iter().copied().collect();
            for (i, &a) in nb.iter().enumerate() {
                for &b in &nb[i + 1..] {
                    changed |= adj[a].insert(b);
                    changed |= adj[b].insert(a);
                }
            }
        }
    }
    let ids = crate::link_ids(model);
    let mut out = Vec::new();
    for (a, set) in adj.iter().enumerate() {
        for &b in set.range(a + 1..) {
            if has_geometry(a) && has_geometry(b) {
                out.push((ids[a], ids[b]));
            }
        }
    }
    out
}
