// driftlab report, typeset with typst. Data: /report.json (the report model, see
// report.json next to the PDF); figure n: /figures/n.svg. Override by putting a file of this
// name in the folder given by `[report] templates`. Same numbering and captions as the HTML.
#let report = json("/report.json")

#set document(title: report.title, date: none)
#set page(paper: "a4", margin: (x: 16mm, y: 18mm), numbering: "1")
#set text(font: ("Libertinus Serif", "New Computer Modern"), size: 10pt, hyphenate: false, ligatures: false)
#set par(justify: false)
#show raw: set text(font: "DejaVu Sans Mono", size: 7.5pt)
#show heading.where(level: 1): it => { pagebreak(weak: true); it }
#set heading(numbering: none)

#let caption(kind, n, body) = block(above: 0.8em, below: 0.5em, breakable: false)[
  #set text(size: 9pt)
  *#kind #n.* #body
]

#let table-block(t) = block(width: 100%, breakable: true)[
  #caption("Table", t.number, t.caption)
  #set text(size: 7.5pt)
  #table(
    columns: t.columns.len(),
    stroke: (x, y) => if y == 0 { (bottom: 0.7pt) } else { (bottom: 0.2pt + luma(200)) },
    inset: (x: 3pt, y: 2.5pt),
    table.header(..t.columns.map(c => {
      if c.unit == none { strong(c.name) } else { [#strong(c.name) \[#c.unit\]] }
    })),
    ..t.rows.flatten().map(c => {
      if c.value == none { table.cell(c.text) } else { table.cell(align: right, c.text) }
    }),
  )
]

#let figure-block(f) = block(width: 100%, breakable: false)[
  #image("/figures/" + str(f.number) + ".svg", width: 100%)
  #caption("Figure", f.number, f.caption)
]

#align(center)[
  #text(size: 17pt, weight: "bold", report.title)
  #v(0.3em)
  #text(size: 9pt)[Pipeline #raw(report.run.pipeline) · run #report.run.date_utc · driftlab #report.run.tool_version · units: #report.run.units.join(", ")]
]

#outline(title: "Contents", depth: 1)

#for s in report.sections {
  heading(level: 1, s.title)
  for b in s.blocks {
    if b.kind == "heading" {
      heading(level: 2, b.text)
    } else if b.kind == "note" {
      block(fill: luma(240), inset: 6pt, width: 100%, b.text)
    } else if b.kind == "table" {
      table-block(b)
    } else if b.kind == "figure" {
      figure-block(b)
    }
  }
}

#let p = report.provenance
= Provenance
Reproduce with #raw(p.command).

Run #report.run.date_utc (UTC) with driftlab #report.run.tool_version.

Pipeline #raw(p.pipeline_file), blake3 #raw(p.pipeline_blake3).

#if p.inputs.len() > 0 {
  set text(size: 7.5pt)
  table(
    columns: 5,
    table.header[*unit*][*role*][*file*][*size* \[bytes\]][*blake3*],
    ..p.inputs.map(i => (i.unit, i.role, raw(i.path), str(i.bytes), raw(i.blake3))).flatten(),
  )
} else [No input files: every source is simulated.]

#if p.stages.len() > 0 {
  set text(size: 7.5pt)
  table(
    columns: 5,
    table.header[*stage*][*kind*][*version*][*cache key* (blake3)][*status*],
    ..p.stages.map(s => (raw(s.id), s.kind, str(s.version), raw(s.key), s.status)).flatten(),
  )
}

Stage versions: #report.run.stage_versions.pairs().map(((k, v)) => k + " " + str(v)).join(", ").

Resolved parameters:
#raw(json.encode(p.parameters), lang: "json", block: true)
