"""Which samples of a run need K: every ``every``-th one, and all of them around K's turns.

A particle run's K is a grid deposit of every particle (docs/physics.md 4), its dearest sample by far:
at tau/200 the samples took about a quarter of a SPAM run at n = 128 and some 13 s of SPAM's 256^2
run. A scene that stops at K's first minimum needs only the first maximum and the first minimum
after it, each refined by the parabola through the three samples around it
(:func:`expansion.core.diagnostics.first_extrema`). So K is evaluated at every ``every``-th sample
(the *coarse* samples) while the states of the samples between are held. When the coarse samples
turn (K_{c-1} at least both of its coarse neighbours, or at most both) the held samples on both
sides of c-1 are evaluated too, and at the end of the run every sample still held is. The history
keeps the samples whose K was evaluated, in time order, and drops the others.

Exactness: each kept sample is the state the full cadence would have sampled (the run still stops
at every sample), so its K is the same number. If K(t) turns at most once within two coarse
spacings, every extremum of the full cadence lies in a span that was evaluated, together with
its two neighbours, and first_extrema finds the same extrema from the kept samples as from all
of them (a test compares both on runs). A run that stops at the first minimum stops at the first
coarse sample that confirms it, up to ``every - 1`` samples after the full cadence would.

With ``every = 1`` every sample is coarse and kept: the history of the full cadence.
"""
from __future__ import annotations


class Thinning:
    """The history of one run's samples under a K cadence of ``every`` samples.

    Offer each sample with :meth:`add`: a coarse one (:meth:`next_is_coarse`) with its ``K``
    already in the row, any other with a ``state`` that ``evaluate(state)`` turns into its K. A row
    without ``K`` at a coarse sample (a scene that does not ask for K) is kept as it comes.
    """

    def __init__(self, every: int, evaluate=None):
        if int(every) != every or every < 1:
            raise ValueError(f"the K cadence must be a whole number of samples >= 1, got {every!r}")
        self.every, self.evaluate = int(every), evaluate
        self.rows: list[dict] = []       # kept, in time order
        self.spans: list[dict] = []      # held, oldest first: the samples after a coarse one up to the next
        self.turns: list[float] = []     # K of the last three coarse samples
        self.count = 0                   # samples offered
        self.evaluations = 0             # K evaluated from held states

    def next_is_coarse(self) -> bool:
        return self.count % self.every == 0

    def add(self, row: dict, state=None) -> None:
        coarse = self.next_is_coarse()
        self.count += 1
        if self.every == 1:          # nothing is held: every sample is kept as it comes
            self.rows.append(row)
            return
        if not self.spans or self.spans[-1]["coarse"] is not None:
            self.spans.append(dict(fine=[], coarse=None, keep=False))
        span = self.spans[-1]
        if not coarse:
            span["fine"].append([row, state])
            return
        span["coarse"] = row
        if row.get("K") is not None:
            self.turns = (self.turns + [row["K"]])[-3:]
            if len(self.turns) == 3 and (self.turns[1] - self.turns[0]) * (self.turns[2] - self.turns[1]) <= 0:
                for s in self.spans[-2:]:
                    self._keep(s)
        while len(self.spans) > 1:
            self._commit(self.spans.pop(0))

    def known(self) -> list[dict]:
        """The rows kept so far and the held ones that will be: what the stop rule may look at."""
        held = [r for s in self.spans for r in ([f[0] for f in s["fine"]] if s["keep"] else [])
                + ([s["coarse"]] if s["coarse"] is not None else [])]
        return self.rows + held

    def flush(self) -> None:
        """The end of the run: evaluate and keep every sample still held."""
        for s in self.spans:
            self._keep(s)
            self._commit(s)
        self.spans = []

    def state(self) -> dict:
        """The held samples and the turn detector, as JSON, for a checkpoint. A checkpoint stores
        numbers, not states, so every held sample is evaluated now, without deciding whether it is
        kept: the history comes out the same as without the checkpoint."""
        for s in self.spans:
            for f in s["fine"]:
                self._evaluate(f)
        return dict(count=self.count, turns=self.turns, evaluations=self.evaluations,
                    spans=[dict(fine=[f[0] for f in s["fine"]], coarse=s["coarse"], keep=s["keep"])
                           for s in self.spans])

    def restore(self, rows: list[dict], state: dict) -> None:
        """Continue from a checkpoint's kept rows and :meth:`state`."""
        self.rows = list(rows)
        self.count, self.turns, self.evaluations = state["count"], list(state["turns"]), state["evaluations"]
        self.spans = [dict(fine=[[r, None] for r in s["fine"]], coarse=s["coarse"], keep=s["keep"])
                      for s in state["spans"]]

    def _evaluate(self, entry) -> None:
        row, state = entry
        if "K" not in row:
            row["K"] = float(self.evaluate(state))
            self.evaluations += 1
        entry[1] = None

    def _keep(self, span) -> None:
        span["keep"] = True
        for f in span["fine"]:
            self._evaluate(f)

    def _commit(self, span) -> None:
        if span["keep"]:
            self.rows.extend(f[0] for f in span["fine"])
        if span["coarse"] is not None:
            self.rows.append(span["coarse"])
