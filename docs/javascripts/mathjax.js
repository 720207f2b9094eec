// MathJax 3 configuration; read by assets/mathjax/tex-svg.js, which mkdocs.yml loads after this
// file (both are served by the site itself: docs/mathjax_hook.py copies MathJax from its package).
// pymdownx.arithmatex (generic mode) wraps $...$ in <span class="arithmatex">\(...\)</span> and
// $$...$$ in <div class="arithmatex">\[...\]</div>; MathJax typesets those and nothing else.
window.MathJax = {
  tex: {
    inlineMath: [["\\(", "\\)"]],
    displayMath: [["\\[", "\\]"]],
    processEscapes: true,
    processEnvironments: true,
  },
  options: {
    ignoreHtmlClass: ".*|",
    processHtmlClass: "arithmatex",
  },
};

// Material's page-change signal (instant navigation swaps the content without a reload).
if (typeof document$ !== "undefined") {
  document$.subscribe(() => {
    if (window.MathJax.typesetPromise) {
      MathJax.startup.output.clearCache();
      MathJax.typesetClear();
      MathJax.texReset();
      MathJax.typesetPromise();
    }
  });
}
