// The tweak page's GLSL editor, built on CodeMirror 6 (bundled by ../build.mjs into
// glphong/tweak/static/editor.js; the page never loads anything from the network).
// One EditorView; one EditorState per file, so each file keeps its own undo history,
// selection and scroll position across tab switches.

import { Annotation, EditorSelection, EditorState, Transaction } from "@codemirror/state";
import {
  EditorView, drawSelection, highlightActiveLine, highlightActiveLineGutter, highlightSpecialChars,
  keymap, lineNumbers,
} from "@codemirror/view";
import { defaultKeymap, history, historyKeymap, indentLess, indentMore } from "@codemirror/commands";
import {
  HighlightStyle, StreamLanguage, bracketMatching, indentOnInput, indentUnit, syntaxHighlighting,
} from "@codemirror/language";
import { highlightSelectionMatches, search, searchKeymap } from "@codemirror/search";
import { forEachDiagnostic, lintGutter, setDiagnostics } from "@codemirror/lint";
import { clike } from "@codemirror/legacy-modes/mode/clike";
import { tags } from "@lezer/highlight";

const words = (s) => Object.fromEntries(s.split(/\s+/).filter(Boolean).map((w) => [w, true]));

// GLSL 3.30 core: the clike tokenizer with the words of the version glphong's programs use.
const glsl = clike({
  name: "glsl",
  keywords: words("attribute const uniform varying layout centroid flat smooth noperspective " +
    "break continue do for while switch case default if else in out inout invariant discard " +
    "return struct precision highp mediump lowp"),
  types: words("float int uint bool void vec2 vec3 vec4 ivec2 ivec3 ivec4 uvec2 uvec3 uvec4 " +
    "bvec2 bvec3 bvec4 mat2 mat3 mat4 mat2x2 mat2x3 mat2x4 mat3x2 mat3x3 mat3x4 mat4x2 " +
    "mat4x3 mat4x4 sampler1D sampler2D sampler3D samplerCube sampler2DShadow sampler2DArray " +
    "isampler2D usampler2D"),
  blockKeywords: words("for while do if else struct switch"),
  builtin: words("radians degrees sin cos tan asin acos atan sinh cosh tanh pow exp log exp2 log2 " +
    "sqrt inversesqrt abs sign floor trunc round ceil fract mod modf min max clamp mix step " +
    "smoothstep isnan isinf length distance dot cross normalize faceforward reflect refract " +
    "matrixCompMult outerProduct transpose determinant inverse lessThan lessThanEqual " +
    "greaterThan greaterThanEqual equal notEqual any all not texture textureLod texelFetch " +
    "textureSize dFdx dFdy fwidth EmitVertex EndPrimitive"),
  atoms: words("true false gl_Position gl_PointSize gl_FragCoord gl_FrontFacing gl_FragDepth " +
    "gl_VertexID gl_InstanceID gl_PrimitiveID gl_in gl_PointCoord"),
  indentSwitch: false,
  hooks: { "#": (stream) => { stream.skipToEnd(); return "meta"; } },
  modeProps: { fold: ["brace"] },
});

const style = HighlightStyle.define([
  { tag: tags.keyword, color: "#c792ea" },
  { tag: [tags.typeName, tags.standard(tags.variableName)], color: "#82aaff" },
  { tag: tags.variableName, color: "#d7dae0" },
  { tag: [tags.number, tags.bool, tags.atom], color: "#f78c6c" },
  { tag: tags.string, color: "#c3e88d" },
  { tag: [tags.comment, tags.lineComment, tags.blockComment], color: "#6b7280", fontStyle: "italic" },
  { tag: [tags.meta, tags.processingInstruction], color: "#89ddff" },
  { tag: tags.operator, color: "#89ddff" },
  { tag: tags.standard(tags.name), color: "#ffcb6b" },
]);

const theme = EditorView.theme({
  "&": { height: "100%", backgroundColor: "#0f1115", color: "#e6e6e6", fontSize: "12px" },
  ".cm-scroller": { fontFamily: 'ui-monospace, "DejaVu Sans Mono", "Liberation Mono", Menlo, monospace',
    lineHeight: "18px", overflow: "auto" },
  ".cm-content": { caretColor: "#5aa9e6" },
  ".cm-cursor, .cm-dropCursor": { borderLeftColor: "#5aa9e6" },
  "&.cm-focused .cm-selectionBackground, .cm-selectionBackground, .cm-content ::selection":
    { backgroundColor: "#264f78" },
  ".cm-gutters": { backgroundColor: "#14161a", color: "#5b616b", border: "none",
    borderRight: "1px solid #2e3238" },
  ".cm-lineNumbers .cm-gutterElement": { minWidth: "4ch" },
  ".cm-activeLine": { backgroundColor: "rgba(255,255,255,0.035)" },
  ".cm-activeLineGutter": { backgroundColor: "rgba(255,255,255,0.06)" },
  "&.cm-focused .cm-matchingBracket": { backgroundColor: "rgba(90,169,230,0.35)", outline: "none" },
  ".cm-panels": { backgroundColor: "#1f2227", color: "#d7dae0" },
  ".cm-panels input, .cm-panels button": { backgroundColor: "#2a2e35", color: "#d7dae0",
    border: "1px solid #3a3f47" },
  ".cm-searchMatch": { backgroundColor: "rgba(255,203,107,0.25)" },
  ".cm-searchMatch-selected": { backgroundColor: "rgba(255,203,107,0.5)" },
  ".cm-tooltip": { backgroundColor: "#1f2227", border: "1px solid #3a3f47", color: "#d7dae0" },
}, { dark: true });

// A change from the server (another page's edit): neither sent back nor undone by Ctrl-Z.
const remote = Annotation.define();

// Tab: spaces to the next indent stop at the caret, or indent the selected lines;
// Shift+Tab: outdent the lines of the selection.
function tab(view) {
  const { state } = view;
  if (state.selection.ranges.some((r) => !r.empty)) return indentMore(view);
  const unit = state.facet(indentUnit);
  view.dispatch(state.changeByRange((range) => {
    const line = state.doc.lineAt(range.head);
    const col = range.head - line.from;
    const spaces = unit.length - (col % unit.length);
    const text = " ".repeat(spaces);
    return { changes: { from: range.head, insert: text }, range: EditorSelection.cursor(range.head + spaces) };
  }), { scrollIntoView: true, userEvent: "input" });
  return true;
}

// The page's Content-Security-Policy allows the <style> elements CodeMirror adds only with the
// nonce the server put in this page (a new one for every load).
const nonceMeta = document.querySelector('meta[name="csp-nonce"]');
const nonce = nonceMeta ? nonceMeta.content : "";

function extensions(onChange) {
  return [
    EditorView.cspNonce.of(nonce),
    lineNumbers(), highlightActiveLineGutter(), highlightSpecialChars(), history(), drawSelection(),
    EditorState.allowMultipleSelections.of(true), indentOnInput(), indentUnit.of("    "),
    EditorState.tabSize.of(4), bracketMatching(), highlightActiveLine(), highlightSelectionMatches(),
    search({ top: true }), lintGutter(), StreamLanguage.define(glsl), syntaxHighlighting(style), theme,
    keymap.of([{ key: "Tab", run: tab, shift: indentLess }, ...searchKeymap, ...historyKeymap,
      ...defaultKeymap]),
    EditorView.updateListener.of((update) => {
      if (!update.docChanged) return;
      if (update.transactions.some((tr) => tr.annotation(remote))) {
        if (update.transactions.every((tr) => tr.annotation(remote) || !tr.docChanged)) return;
      }
      onChange(update.state.doc.toString());
    }),
  ];
}

// The smallest change that turns `a` into `b` (common prefix and suffix kept), so that a
// remote edit leaves the caret where it was.
function diff(a, b) {
  let start = 0;
  const n = Math.min(a.length, b.length);
  while (start < n && a.charCodeAt(start) === b.charCodeAt(start)) start++;
  let endA = a.length, endB = b.length;
  while (endA > start && endB > start && a.charCodeAt(endA - 1) === b.charCodeAt(endB - 1)) { endA--; endB--; }
  return { from: start, to: endA, insert: b.slice(start, endB) };
}

// An editor in `parent`; onChange(file, text) on every edit made here.
function create(parent, { onChange }) {
  const states = new Map();
  let current = null;
  const view = new EditorView({ parent, state: EditorState.create({ extensions: [EditorView.cspNonce.of(nonce), theme] }) });
  const diagnostics = new Map();  // file -> [{line, severity, message}]

  const makeState = (file, text) => EditorState.create({
    doc: text, extensions: extensions((t) => onChange(file, t)),
  });

  function applyDiagnostics() {
    const list = diagnostics.get(current) || [];
    const doc = view.state.doc;
    const marks = list.filter((d) => d.line >= 1).map((d) => {
      const line = doc.line(Math.min(d.line, doc.lines));
      return { from: line.from, to: line.to, severity: d.severity === "warning" ? "warning" : "error",
        message: d.message, source: d.source || "GLSL" };
    });
    view.dispatch(setDiagnostics(view.state, marks));
  }

  return {
    view,
    get current() { return current; },
    has: (file) => states.has(file),
    // Add `file` (or replace its text, history and all, when it is new to the page).
    open(file, text) { if (!states.has(file)) states.set(file, makeState(file, text)); },
    // Show `file` in the view; the file shown before keeps its state (history included).
    show(file) {
      if (!states.has(file) || file === current) return;
      if (current) states.set(current, view.state);
      current = file;
      view.setState(states.get(file));
      applyDiagnostics();
    },
    text(file) {
      if (file === current) return view.state.doc.toString();
      const st = states.get(file);
      return st ? st.doc.toString() : null;
    },
    // Another page's text for `file`: applied as one change outside the undo history.
    setText(file, text) {
      const old = this.text(file);
      if (old === null) { states.set(file, makeState(file, text)); return; }
      if (old === text) return;
      const spec = { changes: diff(old, text), annotations: [remote.of(true), Transaction.addToHistory.of(false)] };
      if (file === current) view.dispatch(spec);
      else states.set(file, states.get(file).update(spec).state);
    },
    // Compile messages: {file: [{line, severity, message}]}; shown at their lines.
    setDiagnostics(byFile) {
      diagnostics.clear();
      for (const [file, list] of Object.entries(byFile)) diagnostics.set(file, list);
      applyDiagnostics();
    },
    diagnostics: (file) => diagnostics.get(file) || [],
    // What the shown file's editor marks now: [{line, severity, message}].
    shown() {
      const out = [];
      forEachDiagnostic(view.state, (d, from) => {
        out.push({ line: view.state.doc.lineAt(from).number, severity: d.severity, message: d.message });
      });
      return out;
    },
    // Put the caret at the start of `line` of the shown file and scroll it into view.
    goToLine(line) {
      const doc = view.state.doc;
      const l = doc.line(Math.max(1, Math.min(line, doc.lines)));
      view.dispatch({ selection: EditorSelection.range(l.from, l.to), scrollIntoView: true });
      view.focus();
    },
    focus() { view.focus(); },
  };
}

window.GlphongEditor = { create };
