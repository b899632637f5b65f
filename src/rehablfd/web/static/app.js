// rehab-lfd clinic: the little plain JS the pages need (no build step, no network but this server).
"use strict";

const CSRF = document.querySelector('meta[name="csrf"]').content;

function post(url, body, contentType) {
  const headers = { "X-CSRF-Token": CSRF };
  if (contentType) headers["Content-Type"] = contentType;
  return fetch(url, { method: "POST", headers, body, credentials: "same-origin" });
}

function jsonOf(id) {
  const el = document.getElementById(id);
  return el ? JSON.parse(el.textContent) : null;
}

function plot(divId, dataId) {
  const fig = jsonOf(dataId);
  if (fig && window.Plotly) Plotly.newPlot(divId, fig.data, fig.layout, { responsive: true, displaylogo: false });
}

// local times for the session lists
document.querySelectorAll(".when[data-t]").forEach((el) => {
  el.textContent = new Date(1000 * parseFloat(el.dataset.t)).toLocaleString();
});

// ------------------------------------------------------------------ upload (dashboard)
const uploadForm = document.getElementById("upload-form");
if (uploadForm) {
  uploadForm.addEventListener("submit", async (ev) => {
    ev.preventDefault();
    const file = document.getElementById("upload-file").files[0];
    const err = document.getElementById("upload-error");
    const bar = document.getElementById("upload-progress");
    err.hidden = true;
    if (!file) return;
    const arm = document.getElementById("upload-arm").value;
    const url = `/api/recordings?arm=${encodeURIComponent(arm)}&name=${encodeURIComponent(file.name)}`;
    // XMLHttpRequest for the upload's own progress; the body is the file itself
    const xhr = new XMLHttpRequest();
    xhr.open("POST", url);
    xhr.setRequestHeader("X-CSRF-Token", CSRF);
    xhr.setRequestHeader("Content-Type", "application/octet-stream");
    bar.hidden = false;
    xhr.upload.onprogress = (e) => { if (e.lengthComputable) bar.value = e.loaded / e.total; };
    xhr.onload = () => {
      let reply = {};
      try { reply = JSON.parse(xhr.responseText); } catch (e) { reply = { detail: xhr.statusText }; }
      if (xhr.status === 201) { window.location = reply.url; return; }
      bar.hidden = true;
      err.textContent = `Upload refused: ${reply.detail || xhr.status}`;
      err.hidden = false;
    };
    xhr.onerror = () => { bar.hidden = true; err.textContent = "Upload failed: the server could not be reached"; err.hidden = false; };
    xhr.send(file);
  });
}

// ------------------------------------------------------------------ perception job
const jobCard = document.getElementById("job");
if (jobCard) {
  const rid = jobCard.dataset.recording;
  const poll = async () => {
    const r = await fetch(`/api/recordings/${rid}`, { credentials: "same-origin" });
    if (!r.ok) return;
    const s = await r.json();
    document.getElementById("job-status").textContent = s.status + (s.status === "perceiving" ? ` ${Math.round(100 * s.progress)} %` : "");
    document.getElementById("job-progress").value = s.progress;
    if (s.status === "ready" || s.status === "failed" || s.status === "approved") { window.location.reload(); return; }
    setTimeout(poll, 500);
  };
  poll();
}

// ------------------------------------------------------------------ review
const overlay = document.getElementById("overlay");
if (overlay) {
  const times = jsonOf("overlay-times") || [];
  const scrub = document.getElementById("scrub");
  const label = document.getElementById("scrub-time");
  scrub.addEventListener("input", () => {
    const i = parseInt(scrub.value, 10);
    overlay.src = `/recordings/${overlay.dataset.recording}/overlay/${i}.jpg`;
    label.textContent = `t = ${(times[i] - (times[0] || 0)).toFixed(2)} s`;
  });
}
plot("fig-path", "fig-path-data");
plot("fig-angles", "fig-angles-data");
plot("fig-progress", "fig-progress-data");

// ------------------------------------------------------------------ live session
const live = document.getElementById("live");
if (live) {
  const job = live.dataset.job;
  const layout = (title, ytitle) => ({ title: { text: title }, xaxis: { title: { text: "t [s]" } },
    yaxis: { title: { text: ytitle } },
    margin: { l: 60, r: 20, t: 40, b: 45 }, template: "plotly_white", legend: { orientation: "h" } });
  Plotly.newPlot("fig-force", [
    { x: [], y: [], name: "corridor low", mode: "lines", line: { color: "#9ab", dash: "dot" } },
    { x: [], y: [], name: "corridor high", mode: "lines", line: { color: "#9ab", dash: "dot" }, fill: "tonexty", fillcolor: "rgba(42,111,151,0.12)" },
    { x: [], y: [], name: "|f|", mode: "lines", line: { color: "#b00020" } },
  ], layout("Interaction force against the GMR corridor", "force [N]"), { responsive: true, displaylogo: false });
  Plotly.newPlot("fig-tunnel", [{ x: [], y: [], name: "tunnel deviation", mode: "lines", line: { color: "#2a6f97" } }],
    layout("Distance from the reference path", "deviation [cm]"), { responsive: true, displaylogo: false });
  const stopButton = document.getElementById("stop");
  stopButton.addEventListener("click", async () => {
    stopButton.disabled = true;
    stopButton.textContent = "STOPPING";
    const r = await post(`/api/live/${job}/stop`);
    if (!r.ok) { stopButton.disabled = false; stopButton.textContent = "STOP"; alert("Stop refused: " + r.status); }
  });
  const events = document.getElementById("live-events");
  const source = new EventSource(`/api/live/${job}/events`);
  source.onmessage = (msg) => {
    const s = JSON.parse(msg.data);
    document.getElementById("live-status").textContent = s.status;
    if (s.message) document.getElementById("live-message").textContent = s.message;
    const p = s.points;
    if (p.length) {
      const t = p.map((q) => q.t);
      Plotly.extendTraces("fig-force", { x: [t, t, t], y: [p.map((q) => q.corridor_lo), p.map((q) => q.corridor_hi), p.map((q) => q.f_norm)] }, [0, 1, 2]);
      Plotly.extendTraces("fig-tunnel", { x: [t], y: [p.map((q) => q.tunnel_dev === null ? null : 100 * q.tunnel_dev)] }, [0]);
      const last = p[p.length - 1];
      document.getElementById("live-progress").value = last.progress || 0;
      document.getElementById("live-progress-text").textContent = `${Math.round(100 * (last.progress || 0))} %`;
      document.getElementById("live-force").textContent = last.f_norm === null ? "-" : last.f_norm.toFixed(1);
      document.getElementById("live-tunnel").textContent = last.tunnel_dev === null ? "-" : (100 * last.tunnel_dev).toFixed(2);
    }
    s.events.forEach((e) => {
      const li = document.createElement("li");
      li.textContent = `${e.t.toFixed(2)} s  ${e.kind}  ${e.detail}`;
      events.appendChild(li);
    });
    if (s.status === "done" || s.status === "failed") {
      stopButton.disabled = true;
      document.getElementById("live-done").hidden = false;
      document.getElementById("live-outcome").textContent = s.outcome || s.status;
      document.getElementById("live-reason").textContent = s.halt_reason ? `(${s.halt_reason})` : "";
      if (s.report && s.session_id) {
        const a = document.getElementById("report-link");
        a.href = `/sessions/${s.session_id}/report`;
        a.hidden = false;
      }
    }
    if (s.final) source.close();
  };
}
