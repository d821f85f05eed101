(function () {
  "use strict";
  // Sorting and filtering only read attributes/textContent and move existing nodes:
  // nothing here turns text into markup.
  function sortValue(cell, numeric) {
    var raw = cell.getAttribute("data-sort");
    if (raw === null) { raw = cell.textContent; }
    if (!numeric) { return raw.toLowerCase(); }
    var v = parseFloat(raw);
    return isNaN(v) ? null : v;
  }
  function sortTable(table, index, th) {
    var body = table.tBodies[0];
    var rows = Array.prototype.slice.call(body.rows);
    var numeric = th.getAttribute("data-type") === "num";
    // first click: numbers best-first (descending), names A-Z; later clicks toggle
    var current = th.getAttribute("aria-sort");
    var asc = current ? current === "descending" : !numeric;
    var dir = asc ? 1 : -1;
    rows.sort(function (a, b) {
      var x = sortValue(a.cells[index], numeric), y = sortValue(b.cells[index], numeric);
      if (x === null && y === null) { return 0; }
      if (x === null) { return 1; }
      if (y === null) { return -1; }
      return x < y ? -dir : x > y ? dir : 0;
    });
    rows.forEach(function (r) { body.appendChild(r); });
    table.classList.add("sorted");  // rows leave their blocks: every row shows its block label
    var heads = th.parentNode.cells;
    for (var i = 0; i < heads.length; i++) { heads[i].removeAttribute("aria-sort"); }
    th.setAttribute("aria-sort", asc ? "ascending" : "descending");
  }
  document.querySelectorAll("table.sortable").forEach(function (table) {
    var head = table.tHead.rows[table.tHead.rows.length - 1];
    Array.prototype.forEach.call(head.cells, function (th, index) {
      th.tabIndex = 0;
      th.addEventListener("click", function () { sortTable(table, index, th); });
      th.addEventListener("keydown", function (e) {
        if (e.key === "Enter") { sortTable(table, index, th); }
      });
    });
  });
  var box = document.getElementById("ep-filter");
  var status = document.getElementById("ep-status");
  var config = document.getElementById("ep-config");
  var trial = document.getElementById("ep-trial");
  var count = document.getElementById("ep-count");
  var episodes = document.querySelectorAll("details.episode");
  function filter() {
    var q = box ? box.value.trim().toLowerCase() : "";
    var s = status ? status.value : "";
    var c = config ? config.value : "";
    var t = trial ? trial.value : "";
    var shown = 0;
    episodes.forEach(function (el) {
      var ok = (!q || (el.getAttribute("data-search") || "").indexOf(q) !== -1) &&
               (!s || el.getAttribute("data-status") === s) &&
               (!c || el.getAttribute("data-config") === c) &&
               (!t || el.getAttribute("data-trial") === t);
      el.hidden = !ok;
      if (ok) { shown += 1; }
    });
    if (count) { count.textContent = String(shown); }
  }
  if (box) { box.addEventListener("input", filter); }
  [status, config, trial].forEach(function (el) {
    if (el) { el.addEventListener("change", filter); }
  });
  filter();
  document.body.setAttribute("data-ready", "1");
})();
