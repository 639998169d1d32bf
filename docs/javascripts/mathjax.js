// MathJax for the pages that have math (pymdownx.arithmatex, generic mode: \( \) and \[ \]).
// It is loaded from a CDN by the browser, and only when the page has math: the site itself
// fetches nothing at build time (docs/dependencies.md).
window.MathJax = {
  tex: {
    inlineMath: [["\\(", "\\)"]],
    displayMath: [["\\[", "\\]"]],
    processEscapes: true,
    processEnvironments: true
  },
  options: {
    ignoreHtmlClass: ".*|",
    processHtmlClass: "arithmatex"
  }
};

(function () {
  function load() {
    if (!document.querySelector(".arithmatex") || document.getElementById("mathjax-script")) {
      return;
    }
    var script = document.createElement("script");
    script.id = "mathjax-script";
    script.src = "https://cdn.jsdelivr.net/npm/mathjax@3/es5/tex-mml-chtml.js";
    script.async = true;
    document.head.appendChild(script);
  }
  if (document.readyState === "loading") {
    document.addEventListener("DOMContentLoaded", load);
  } else {
    load();
  }
})();
