"""The scorecard's style sheet and its filter script (plain CSS and JavaScript, no network),
inlined into the page by :mod:`thesis_rl.repro.scorecard`."""

CSS = """
<style>
.sc{font-size:.92em;container:sc / inline-size}
.sc-wrap{overflow-x:auto;max-width:100%;margin-bottom:1em}
.sc-badge{display:inline-block;padding:1px 8px;border-radius:10px;font-size:.85em;font-weight:600;
  white-space:nowrap;line-height:1.6}
.sc-tag{display:inline-block;padding:0 6px;border:1px solid currentColor;border-radius:10px;
  font-size:.75em;white-space:nowrap;opacity:.8;margin:0 2px}
.sc-bar{display:flex;height:14px;border-radius:4px;overflow:hidden;width:12em;max-width:30vw}
.sc-bar span{display:block;height:100%}
table.sc-summary{border-collapse:collapse}
table.sc-summary td,table.sc-summary th{padding:3px 8px;vertical-align:middle;text-align:left}
.sc-filters{display:flex;flex-wrap:wrap;gap:4px 6px;align-items:center;margin:.6em 0 1em}
.sc-filters button{font:inherit;font-size:.85em;padding:1px 9px;border-radius:10px;cursor:pointer;
  border:1px solid #8888;background:transparent;color:inherit}
.sc-filters button[aria-pressed=true]{background:#8884;font-weight:600}
.sc-filters .sc-label{font-size:.85em;opacity:.75;margin-left:6px}
details.sc-claim{border-bottom:1px solid #8884}
details.sc-claim>summary,.sc-head{display:grid;gap:2px 10px;padding:6px 2px;
  grid-template-columns:12.5em minmax(0,1fr) 8em 13em;align-items:baseline}
details.sc-claim>summary{cursor:pointer;list-style:none}
details.sc-claim>summary::-webkit-details-marker{display:none}
details.sc-claim>summary>.sc-v::before{content:"\\25B8  ";opacity:.6}
details.sc-claim[open]>summary>.sc-v::before{content:"\\25BE  "}
details.sc-claim>summary span{min-width:0;overflow-wrap:anywhere}
.sc-n{display:contents}
.sc-head{font-weight:600;font-size:.85em;border-bottom:2px solid #8886;padding:2px}
.sc-num{font-variant-numeric:tabular-nums}
.sc-more{padding:4px 2px 10px 1em;font-size:.92em}
.sc-more dl{display:grid;grid-template-columns:9em minmax(0,1fr);gap:3px 10px;margin:0}
.sc-more dt{font-weight:600;opacity:.8}
.sc-more dd{margin:0;min-width:0;overflow-wrap:anywhere}
.sc-more ul{margin:0;padding-left:1.2em}
.sc-more code,.sc code{font-size:.85em;overflow-wrap:anywhere;white-space:normal}
.sc small{opacity:.75}
.sc-count{white-space:nowrap;display:inline-block;margin:1px 0}
@container sc (max-width:820px){
  details.sc-claim>summary{grid-template-columns:12.5em minmax(0,1fr)}
  .sc-n{display:block;grid-column:2}
  .sc-n>.sc-num:not(:empty)+.sc-num::before{content:" \\00B7  "}
  .sc-head{display:none}
}
@container sc (max-width:520px){
  details.sc-claim>summary{grid-template-columns:minmax(0,1fr)}
  .sc-n{grid-column:1}
  .sc-more{padding-left:2px}
  table.sc-summary td:nth-child(3),table.sc-summary th:nth-child(3){display:none}
  .sc-more dl{grid-template-columns:minmax(0,1fr)}
  .sc-more dt{margin-top:4px}
}
</style>
"""
JS = """
<script>
(function(){
  const root = document.currentScript.closest('.sc') || document;
  const state = {chapter: 'all', verdict: 'all'};
  function apply(){
    root.querySelectorAll('details.sc-claim').forEach(d => {
      const ok = (state.chapter === 'all' || d.dataset.chapter === state.chapter)
        && (state.verdict === 'all' || d.dataset.verdict === state.verdict);
      d.hidden = !ok;
    });
    root.querySelectorAll('.sc-group').forEach(g => {
      g.hidden = !g.querySelector('details.sc-claim:not([hidden])');
    });
  }
  root.querySelectorAll('.sc-filters button').forEach(b => b.addEventListener('click', () => {
    state[b.dataset.key] = b.dataset.value;
    root.querySelectorAll(`.sc-filters button[data-key=${b.dataset.key}]`)
      .forEach(o => o.setAttribute('aria-pressed', String(o === b)));
    apply();
  }));
})();
</script>
"""
