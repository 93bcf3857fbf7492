// MathJax configuration for pymdownx.arithmatex (generic mode): renders the $$…$$ and $…$
// LaTeX that hiac_design.symbolic writes into theory.md.
window.MathJax = {
  tex: { inlineMath: [["\\(", "\\)"]], displayMath: [["\\[", "\\]"]],
         processEscapes: true, processEnvironments: true },
  options: { ignoreHtmlClass: ".*|", processHtmlClass: "arithmatex" }
};
