//! The one rendering interface: a report is a [`Document`] of blocks
//! (headings, paragraphs, tables, images), and each output format is a
//! [`Renderer`] of it: [`Markdown`] for `report.md`, [`Terminal`] for what a
//! command prints, [`Html`] for the page. An experiment writes its document
//! once; every format shows the same content.

use std::fmt::Write as _;

/// A table of text cells: a head and rows of the same width.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Table {
    pub head: Vec<String>,
    pub rows: Vec<Vec<String>>,
}

impl Table {
    /// A table with this head and no rows yet.
    pub fn new<S: Into<String>>(head: impl IntoIterator<Item = S>) -> Table {
        Table {
            head: head.into_iter().map(Into::into).collect(),
            rows: Vec::new(),
        }
    }

    /// Add a row.
    pub fn row<S: Into<String>>(&mut self, cells: impl IntoIterator<Item = S>) {
        self.rows.push(cells.into_iter().map(Into::into).collect());
    }
}

/// One block of a report.
#[derive(Clone, Debug, PartialEq)]
pub enum Block {
    /// A heading of level 1 (the title) to 3.
    Heading(usize, String),
    /// A paragraph; `code` spans in backticks and `**bold**` are allowed.
    Paragraph(String),
    /// A table.
    Table(Table),
    /// An image file beside the report, with its alternative text.
    Image { src: String, alt: String },
}

/// A report: blocks in reading order.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Document {
    pub blocks: Vec<Block>,
}

impl Document {
    /// An empty document.
    pub fn new() -> Document {
        Document::default()
    }

    /// Add a heading.
    pub fn heading(&mut self, level: usize, text: impl Into<String>) -> &mut Document {
        self.blocks.push(Block::Heading(level, text.into()));
        self
    }

    /// Add a paragraph.
    pub fn paragraph(&mut self, text: impl Into<String>) -> &mut Document {
        self.blocks.push(Block::Paragraph(text.into()));
        self
    }

    /// Add a table.
    pub fn table(&mut self, table: Table) -> &mut Document {
        self.blocks.push(Block::Table(table));
        self
    }

    /// Add an image.
    pub fn image(&mut self, src: impl Into<String>, alt: impl Into<String>) -> &mut Document {
        self.blocks.push(Block::Image {
            src: src.into(),
            alt: alt.into(),
        });
        self
    }

    /// Add every block of `other`.
    pub fn extend(&mut self, other: Document) -> &mut Document {
        self.blocks.extend(other.blocks);
        self
    }

    /// The tables of the document, in order.
    pub fn tables(&self) -> impl Iterator<Item = &Table> {
        self.blocks.iter().filter_map(|b| match b {
            Block::Table(t) => Some(t),
            _ => None,
        })
    }
}

/// An output format of documents.
pub trait Renderer {
    /// The document in this format.
    fn render(&self, doc: &Document) -> String;
}

/// `report.md`: GitHub-flavoured Markdown.
#[derive(Clone, Copy, Debug, Default)]
pub struct Markdown;

impl Renderer for Markdown {
    fn render(&self, doc: &Document) -> String {
        let mut out = String::new();
        for (i, b) in doc.blocks.iter().enumerate() {
            if i > 0 {
                out.push('\n');
            }
            match b {
                Block::Heading(level, text) => {
                    let _ = writeln!(out, "{} {text}", "#".repeat((*level).clamp(1, 6)));
                }
                Block::Paragraph(text) => {
                    let _ = writeln!(out, "{text}");
                }
                Block::Image { src, alt } => {
                    let _ = writeln!(out, "![{alt}]({src})");
                }
                Block::Table(t) => {
                    let cell = |c: &str| c.replace('|', "\\|");
                    let head: Vec<String> = t.head.iter().map(|c| cell(c)).collect();
                    let _ = writeln!(
                        out,
                        "| {} |\n|{}",
                        head.join(" | "),
                        "---|".repeat(t.head.len())
                    );
                    for r in &t.rows {
                        let row: Vec<String> = r.iter().map(|c| cell(c)).collect();
                        let _ = writeln!(out, "| {} |", row.join(" | "));
                    }
                }
            }
        }
        out
    }
}

/// What a command prints: headings underlined, paragraphs wrapped, tables
/// aligned in columns; images left out.
#[derive(Clone, Copy, Debug)]
pub struct Terminal {
    /// Columns to wrap paragraphs at.
    pub width: usize,
}

impl Default for Terminal {
    fn default() -> Terminal {
        Terminal { width: 100 }
    }
}

/// Markup of a paragraph removed for plain text.
fn plain(text: &str) -> String {
    text.replace("**", "").replace('`', "")
}

/// `text` wrapped at `width` columns (words are never split).
pub fn wrap(text: &str, width: usize, indent: &str) -> String {
    let mut out = String::new();
    let mut line = String::new();
    for word in text.split_whitespace() {
        if !line.is_empty() && line.chars().count() + 1 + word.chars().count() > width {
            let _ = writeln!(out, "{indent}{line}");
            line.clear();
        }
        if !line.is_empty() {
            line.push(' ');
        }
        line.push_str(word);
    }
    if !line.is_empty() {
        let _ = writeln!(out, "{indent}{line}");
    }
    out
}

/// A plain-text table with aligned columns (the last column unpadded).
pub fn text_table(head: &[String], rows: &[Vec<String>]) -> String {
    let widths: Vec<usize> = (0..head.len())
        .map(|i| {
            rows.iter()
                .filter_map(|r| r.get(i))
                .map(|c| c.chars().count())
                .chain([head[i].chars().count()])
                .max()
                .unwrap_or(0)
        })
        .collect();
    let line = |cells: &[String]| {
        let mut l = cells
            .iter()
            .zip(&widths)
            .map(|(c, w)| format!("{c:<w$}"))
            .collect::<Vec<_>>()
            .join("  ");
        l.truncate(l.trim_end().len());
        l
    };
    let mut out = line(head) + "\n";
    for r in rows {
        out.push_str(&line(r));
        out.push('\n');
    }
    out
}

/// The columns' widths of a plain-text table.
fn column_widths(head: &[String], rows: &[Vec<String>]) -> Vec<usize> {
    (0..head.len())
        .map(|i| {
            rows.iter()
                .filter_map(|r| r.get(i))
                .map(|c| c.chars().count())
                .chain([head[i].chars().count()])
                .max()
                .unwrap_or(0)
        })
        .collect()
}

/// [`text_table`] within `width` columns: a table wider than that is printed
/// in parts, each repeating the leading columns that name a row (the first,
/// and after it those whose cells hold no digit, such as learner and critic),
/// each part as wide as fits.
pub fn fitted_table(head: &[String], rows: &[Vec<String>], width: usize) -> String {
    let widths = column_widths(head, rows);
    let total = |cols: &[usize]| -> usize {
        cols.iter().map(|&i| widths[i]).sum::<usize>() + 2 * cols.len().saturating_sub(1)
    };
    let all: Vec<usize> = (0..head.len()).collect();
    if total(&all) <= width {
        return text_table(head, rows);
    }
    let names_rows = |i: usize| {
        rows.iter()
            .filter_map(|r| r.get(i))
            .all(|c| !c.chars().any(|ch| ch.is_ascii_digit()))
    };
    let mut keys: Vec<usize> = Vec::new();
    for i in 0..head.len().saturating_sub(1) {
        let mut with = keys.clone();
        with.push(i);
        // The first column always names the rows; the next ones when they hold words.
        if (i > 0 && !names_rows(i)) || total(&with) > width / 2 {
            break;
        }
        keys = with;
    }
    let pick = |cells: &[String], cols: &[usize]| -> Vec<String> {
        cols.iter()
            .map(|&i| cells.get(i).cloned().unwrap_or_default())
            .collect()
    };
    let mut parts = Vec::new();
    let mut next = keys.len();
    while next < head.len() {
        let mut cols = keys.clone();
        // At least one column a part, even one wider than the terminal.
        cols.push(next);
        next += 1;
        while next < head.len() {
            let mut with = cols.clone();
            with.push(next);
            if total(&with) > width {
                break;
            }
            cols = with;
            next += 1;
        }
        let part_rows: Vec<Vec<String>> = rows.iter().map(|r| pick(r, &cols)).collect();
        parts.push(text_table(&pick(head, &cols), &part_rows));
    }
    parts.join("\n")
}

impl Renderer for Terminal {
    fn render(&self, doc: &Document) -> String {
        let mut out = String::new();
        for b in &doc.blocks {
            match b {
                Block::Heading(_, text) => {
                    let t = plain(text);
                    let _ = writeln!(out, "\n{t}\n{}", "-".repeat(t.chars().count()));
                }
                Block::Paragraph(text) => {
                    out.push_str(&wrap(&plain(text), self.width, ""));
                }
                Block::Table(t) => out.push_str(&fitted_table(&t.head, &t.rows, self.width)),
                Block::Image { .. } => {}
            }
        }
        out
    }
}

/// Escape text for HTML.
pub fn escape(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for ch in s.chars() {
        match ch {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&#39;"),
            _ => out.push(ch),
        }
    }
    out
}

/// HTML for a page section: escaped text, `code` spans and bold kept as markup;
/// images are left to the page, which embeds them itself.
#[derive(Clone, Copy, Debug, Default)]
pub struct Html;

/// `code` and `**bold**` of a paragraph as HTML, the rest escaped.
fn inline_html(text: &str) -> String {
    let mut out = String::new();
    for (i, part) in text.split('`').enumerate() {
        if i % 2 == 1 {
            let _ = write!(out, "<code>{}</code>", escape(part));
        } else {
            for (j, bit) in part.split("**").enumerate() {
                if j % 2 == 1 {
                    let _ = write!(out, "<strong>{}</strong>", escape(bit));
                } else {
                    out.push_str(&escape(bit));
                }
            }
        }
    }
    out
}

impl Renderer for Html {
    fn render(&self, doc: &Document) -> String {
        let mut out = String::new();
        for b in &doc.blocks {
            match b {
                Block::Heading(level, text) => {
                    let l = (*level + 1).clamp(2, 4);
                    let _ = writeln!(out, "<h{l}>{}</h{l}>", inline_html(text));
                }
                Block::Paragraph(text) => {
                    let _ = writeln!(out, "<p>{}</p>", inline_html(text));
                }
                Block::Table(t) => {
                    out.push_str("<div class=\"table-wrap\"><table><thead><tr>");
                    for h in &t.head {
                        let _ = write!(out, "<th>{}</th>", escape(h));
                    }
                    out.push_str("</tr></thead><tbody>");
                    for r in &t.rows {
                        out.push_str("<tr>");
                        for c in r {
                            let _ = write!(out, "<td>{}</td>", escape(c));
                        }
                        out.push_str("</tr>");
                    }
                    out.push_str("</tbody></table></div>\n");
                }
                Block::Image { .. } => {}
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn doc() -> Document {
        let mut t = Table::new(["a", "b|c"]);
        t.row(["1", "<2>"]);
        let mut d = Document::new();
        d.heading(1, "Title")
            .paragraph("one `code` and **bold**")
            .table(t)
            .image("x.png", "an x");
        d
    }

    #[test]
    fn each_renderer_shows_the_same_content() {
        let d = doc();
        let md = Markdown.render(&d);
        assert!(
            md.contains("# Title\n")
                && md.contains("| a | b\\|c |")
                && md.contains("![an x](x.png)"),
            "{md}"
        );
        let term = Terminal::default().render(&d);
        assert!(
            term.contains("Title\n-----") && term.contains("one code and bold"),
            "{term}"
        );
        assert!(term.contains("a  b|c") && term.contains("1  <2>"), "{term}");
        let html = Html.render(&d);
        assert!(
            html.contains("<code>code</code>") && html.contains("<td>&lt;2&gt;</td>"),
            "{html}"
        );
    }

    #[test]
    fn a_wide_table_is_printed_in_parts_that_fit_and_repeat_the_row_names() {
        let head: Vec<String> = ["learner", "critic"]
            .into_iter()
            .map(String::from)
            .chain((0..12).map(|i| format!("measure {i}")))
            .collect();
        let rows: Vec<Vec<String>> = ["q-learning", "expected-sarsa"]
            .into_iter()
            .map(|l| {
                [l.to_string(), "traffic".to_string()]
                    .into_iter()
                    .chain((0..12).map(|i| format!("0.{i}00 ± 0.017")))
                    .collect()
            })
            .collect();
        assert!(
            text_table(&head, &rows)
                .lines()
                .any(|l| l.chars().count() > 100)
        );
        let fitted = fitted_table(&head, &rows, 100);
        for line in fitted.lines() {
            assert!(line.chars().count() <= 100, "{line}");
        }
        // Every cell is still there, and each part names its rows.
        for i in 0..12 {
            assert!(fitted.contains(&format!("measure {i}")), "{fitted}");
        }
        let parts = fitted.split("\n\n").count();
        assert!(parts >= 2, "{fitted}");
        assert_eq!(
            fitted.matches("expected-sarsa  traffic").count(),
            parts,
            "{fitted}"
        );
        // A table that fits is left as it is.
        assert_eq!(
            fitted_table(
                &head[..4],
                &rows.iter().map(|r| r[..4].to_vec()).collect::<Vec<_>>(),
                100
            ),
            text_table(
                &head[..4],
                &rows.iter().map(|r| r[..4].to_vec()).collect::<Vec<_>>()
            )
        );
    }

    #[test]
    fn paragraphs_wrap_at_the_width() {
        let text = "word ".repeat(50);
        for line in wrap(&text, 30, "").lines() {
            assert!(line.chars().count() <= 30, "{line}");
        }
    }
}
