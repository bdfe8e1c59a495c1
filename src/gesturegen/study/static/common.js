// What the pages of `gesturegen study serve` share: talking to the server (`api`), showing
// one section (`show`) and the participant's id's key in this browser; and, for the
// human-likeness page and the pairs page, starting and resuming, the progress bar and posting
// an answer (`init`, `submit`). The ranking page (app.js) keeps its own flow on `api` and
// `show`. The server decides the order and the next unanswered item; a page only shows it
// (its `render(next)`) and collects the answer.
"use strict";

window.GGStudy = (function () {
  const STORAGE_KEY = "gesturegen-study-participant";
  const $ = (id) => document.getElementById(id);
  let participant = null;
  let page = null;          // {noun, render(next, study)}
  let study = null;         // /api/study

  async function api(path, body) {
    const res = await fetch(path, body === undefined ? {} : {
      method: "POST",
      headers: {"Content-Type": "application/json"},
      body: JSON.stringify(body),
    });
    let data = null;
    try { data = await res.json(); } catch (e) { data = {error: "the server sent no JSON"}; }
    if (!res.ok) throw new Error(data.error || ("HTTP " + res.status));
    return data;
  }

  function show(section) {
    for (const id of ["welcome", "trial", "done"]) $(id).hidden = id !== section;
  }

  function say(text) { $("message").textContent = text; }

  function handle(state) {
    $("progress-box").hidden = false;
    const n = state.n_total, k = state.n_done;
    $("progress").max = n;
    $("progress").value = k;
    $("progress-text").textContent = state.next
      ? page.noun + " " + (k + 1) + " of " + n
      : "All " + n + " " + page.noun.toLowerCase() + "s answered";
    if (!state.next) {
      document.body.dataset.item = "";
      show("done");
      return;
    }
    show("trial");
    const id = state.next.page || state.next.pair;
    if (document.body.dataset.item !== id) {
      document.body.dataset.item = id;
      page.render(state.next, study);
    }
  }

  async function start(id) {
    $("welcome-message").textContent = "";
    try {
      const state = await api("/api/start", {participant: id});
      participant = state.participant;
      try { localStorage.setItem(STORAGE_KEY, participant); } catch (e) { /* private mode */ }
      handle(state);
      if (state.next && state.n_done > 0) say("Welcome back: continuing where you left off.");
    } catch (e) {
      $("welcome-message").textContent = e.message;
    }
  }

  // Post one answer (the item's fields; the participant is added). True once it is stored.
  async function submit(answer) {
    try {
      const state = await api("/api/answer", Object.assign({participant}, answer));
      say(state.stored ? "Saved." : "This was answered before; the first answer is kept.");
      handle(state);
      return true;
    } catch (e) {
      say("Could not save (" + e.message + "). Check the connection and try again.");
      return false;
    }
  }

  // A page calls this once: `noun` names its items ("Page", "Pair"), `render` shows one.
  async function init(options) {
    page = options;
    try { study = await api("/api/study"); } catch (e) {
      $("welcome-message").textContent = "The study server does not answer (" + e.message + ").";
      return;
    }
    $("start-form").addEventListener("submit", (ev) => {
      ev.preventDefault();
      start($("participant").value.trim());
    });
    const fromUrl = new URLSearchParams(location.search).get("participant");
    let remembered = null;
    try { remembered = localStorage.getItem(STORAGE_KEY); } catch (e) { /* private mode */ }
    $("participant").value = fromUrl || remembered || "";
    if (fromUrl) start(fromUrl); else $("participant").focus();
  }

  return {init, submit, say, $, api, show, STORAGE_KEY};
})();
