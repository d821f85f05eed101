"""Grammar-constrained decoding over token sequences, for any tokenizer.

A program is a sequence of *elements*: verbs ``[WALK]`` and arguments ``<kitchen> (1)`` (an
object class of the scene and a script id seen in training), steps separated by newlines
(the canonical target form ``[WALK] <kitchen> (1)\\n[GRAB] <cup> (1)``). Each element is
tokenized by the model's own tokenizer *in context* (an argument after ``]`` or after ``)``,
a verb at the start or after a newline), so byte-level BPE (``Ġ<``, ``kitchen``, ``>``),
WordPiece (``<``, ``kitchen``, ``##_``...) and SentencePiece unigram (``▁<``, ``kit``...)
are all handled the same way: the allowed next tokens are the children of the current node
of a trie of those piece sequences, and an element's end hands over to the tries of the
elements the step grammar allows next. Nothing classifies a single token by its spelling.

The step grammar itself is the one of :mod:`vheval.models.train.grammar` (verb arities learned
from the targets, scene objects only, the "reached objects" rule for non-navigation verbs,
``min_steps`` / ``max_steps``). The interface is the same too (``object_mask`` gives the
per-request constraint, ``allowed_mask`` / ``sequence_masks`` the masks), so
:class:`~vheval.models.train.grammar.GrammarLogitsProcessor` drives either grammar from any
``generate`` call. torch is imported inside the methods.
"""

from __future__ import annotations

import re
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

from vheval.errors import ConfigError

if TYPE_CHECKING:
    import torch

__all__ = ["GRAMMAR_VERSION", "SceneObjects", "StepTrieGrammar", "ids_from_programs"]

#: card ``decoding.grammar_version`` of this grammar (absent: the surface-form grammar)
GRAMMAR_VERSION = 2
_ID = re.compile(r"<[^<>]+>\s*\(([\d.]+)\)")
_CACHE_LIMIT = 20000


def ids_from_programs(programs: Iterable[str]) -> tuple[str, ...]:
    """The script ids (``"1"``, ``"2"``) used by ``programs``, sorted numerically."""
    seen = {m.group(1) for text in programs for m in _ID.finditer(text)}
    return tuple(sorted(seen, key=lambda s: (float(s), s)))


class _Node:
    """A trie node: children by token id, the element ending here (if any), and the verbs /
    objects of every element below (to prune by the reached rule without a walk)."""

    __slots__ = ("children", "leaf", "names")

    def __init__(self) -> None:
        self.children: dict[int, _Node] = {}
        self.leaf: str | None = None
        self.names: set[str] = set()


def _insert(root: _Node, pieces: Sequence[int], name: str) -> None:
    node = root
    node.names.add(name)
    for tok in pieces:
        node = node.children.setdefault(tok, _Node())
        node.names.add(name)
    if node.leaf is not None and node.leaf != name:
        raise ConfigError(f"the tokenizer spells {node.leaf!r} and {name!r} the same way",
                          hint="the grammar needs a tokenizer that tells program elements apart")
    node.leaf = name


@dataclass(frozen=True, slots=True)
class SceneObjects:
    """The per-request constraint: the object classes one scene holds (``None``: all)."""

    names: frozenset[str] | None


@dataclass(frozen=True, slots=True)
class _Pos:
    """Where decoding stands: the step grammar's state and the trie node inside an element."""

    phase: str  # "verb": a new step or the end; "arg"; "arg_or_verb" (optional 2nd argument)
    steps: int = 0
    n_args: int = 0
    arity: tuple[int, ...] = (0,)
    free: bool = True  # the current verb may name unreached objects
    reached: frozenset[str] = frozenset()
    step_objects: tuple[str, ...] = ()
    node: _Node | None = None  # inside an element: the trie node reached so far
    trie: str = ""  # which trie the node belongs to ("verb0", "verbN", "arg0", "argN")
    ended: bool = False


@dataclass(frozen=True, slots=True)
class StepTrieGrammar:
    """The step grammar as tries of the tokenizer's own pieces (build with :meth:`build`)."""

    tokenizer: Any = field(repr=False, compare=False)
    vocab_size: int
    eos_id: int
    skip: frozenset[int]
    verbs: Mapping[str, tuple[int, ...]]
    """Verb -> allowed argument counts."""
    ids: tuple[str, ...]
    """Script ids an argument may carry."""
    objects: frozenset[str]
    """Object classes used when a request has no scene graph."""
    min_steps: int = 1
    max_steps: int | None = None
    navigation: frozenset[str] | None = None
    """Verbs whose arguments may be any scene object; None disables the reached rule."""
    _cache: dict[Any, Any] = field(default_factory=dict, compare=False, repr=False)

    @classmethod
    def build(
        cls, tokenizer: Any, *, vocab_size: int, eos_id: int, special_ids: Iterable[int],
        arities: Mapping[str, Sequence[int]], ids: Sequence[str], objects: Iterable[str],
        min_steps: int = 1, max_steps: int | None = None,
        navigation: Iterable[str] | None = None,
    ) -> StepTrieGrammar:
        """The grammar for ``tokenizer`` (``verbs`` / ``ids`` / default ``objects`` as learned
        from the training data; see :func:`~vheval.models.train.grammar.arities_from_programs`).

        Raises:
            ConfigError: no verbs or ids, or the tokenizer cannot spell a verb (unknown pieces)
                or merges pieces across element boundaries.
        """
        verbs = {v.upper(): tuple(sorted(set(n))) for v, n in arities.items()}
        if not verbs or not ids:
            raise ConfigError(f"the grammar needs verbs and ids (got {len(verbs)} verbs, "
                              f"{len(ids)} ids)", hint="train on programs with steps")
        nav = None if navigation is None else frozenset(n.upper() for n in navigation)
        special = frozenset(int(i) for i in special_ids) - {eos_id}
        grammar = cls(tokenizer, vocab_size, eos_id, special, verbs, tuple(ids),
                      frozenset(o.lower() for o in objects), min_steps, max_steps, nav)
        for trie in ("verb0", "verbN"):
            grammar._verb_trie(trie)  # raise now, not mid-generation
        return grammar

    def to_dict(self) -> dict[str, Any]:
        """Summary for cards and ``describe()``."""
        return {"version": GRAMMAR_VERSION, "min_steps": self.min_steps,
                "max_steps": self.max_steps, "n_verbs": len(self.verbs),
                "n_objects": len(self.objects), "n_ids": len(self.ids)}

    # -- tokenization in context -------------------------------------------------------------

    def _encode(self, text: str) -> list[int]:
        return list(self.tokenizer(text, add_special_tokens=False)["input_ids"])

    def _pieces(self, context: str, texts: Sequence[str]) -> list[tuple[int, ...] | None]:
        """The tokens each of ``texts`` adds after ``context`` (None: it has unknown pieces)."""
        base = self._encode(context)
        fulls = self.tokenizer([context + t for t in texts],
                               add_special_tokens=False)["input_ids"]
        unk = getattr(self.tokenizer, "unk_token_id", None)
        out: list[tuple[int, ...] | None] = []
        for text, full in zip(texts, fulls, strict=True):
            if list(full[: len(base)]) != base:
                raise ConfigError(
                    f"the tokenizer merges {text!r} with the text before it ({context!r})",
                    hint="grammar-constrained decoding needs a pre-tokenizer that splits at "
                    "spaces and newlines (byte-level BPE, WordPiece and SentencePiece do)")
            piece = tuple(int(t) for t in full[len(base):])
            out.append(None if not piece or (unk is not None and unk in piece) else piece)
        return out

    def _verb_trie(self, trie: str) -> _Node:
        key = ("trie", trie)
        if key not in self._cache:
            root = _Node()
            ctx, sep = ("", "") if trie == "verb0" else (f"[{min(self.verbs)}] <a> (1)", "\n")
            names = sorted(self.verbs)
            for verb, pieces in zip(names, self._pieces(ctx, [f"{sep}[{v}]" for v in names]),
                                    strict=True):
                if pieces is None:
                    raise ConfigError(f"the tokenizer cannot spell [{verb}] (unknown pieces)",
                                      hint="train the tokenizer on program texts")
                _insert(root, pieces, verb)
            self._cache[key] = root
        node: _Node = self._cache[key]
        return node

    def _arg_trie(self, trie: str, names: frozenset[str]) -> _Node:
        key = (trie, names)
        tries: dict[Any, _Node] = self._cache.setdefault("args", {})
        if key not in tries:
            root = _Node()
            ctx = f"[{min(self.verbs)}]" if trie == "arg0" else f"[{min(self.verbs)}] <a> (1)"
            leaves = [(n, i) for n in sorted(names) for i in self.ids]
            texts = [f" <{n}> ({i})" for n, i in leaves]
            for (name, i), pieces in zip(leaves, self._pieces(ctx, texts), strict=True):
                if pieces is not None:
                    _insert(root, pieces, f"{name}\0{i}")
            if len(tries) > 256:
                tries.clear()
            tries[key] = root
        return tries[key]

    # -- the step grammar ----------------------------------------------------------------------

    def object_mask(self, names: Iterable[str] | None) -> SceneObjects:
        """The constraint for a request whose scene holds ``names`` (None: the default set)."""
        return SceneObjects(None if names is None else frozenset(n.lower() for n in names))

    def _scene(self, scene: Any) -> frozenset[str]:
        names = scene.names if isinstance(scene, SceneObjects) else None
        return self.objects if not names else names

    def _arg_names(self, pos: _Pos, scene: frozenset[str]) -> frozenset[str]:
        """Objects the next argument may name (the reached rule, never an empty choice)."""
        if pos.free or self.navigation is None:
            return scene
        limited = scene & pos.reached
        return limited or scene

    def _verb_names(self, pos: _Pos) -> frozenset[str]:
        nav_only = self.navigation is not None and not pos.reached and not pos.step_objects
        key = ("verb_names", nav_only)
        hit: frozenset[str] | None = self._cache.get(key)
        if hit is None:
            hit = (frozenset(v for v, ar in self.verbs.items()
                             if v in (self.navigation or ()) or max(ar) == 0)
                   if nav_only else frozenset(self.verbs))
            self._cache[key] = hit
        return hit

    def _leaves(self, names: frozenset[str]) -> frozenset[str]:
        """The trie leaves ``name\\0id`` of ``names`` with every script id (memoised: decoding
        asks for the same few name sets at every token)."""
        memo: dict[frozenset[str], frozenset[str]] = self._cache.setdefault("leaves", {})
        hit = memo.get(names)
        if hit is None:
            hit = frozenset(f"{n}\0{i}" for n in names for i in self.ids)
            if len(memo) > _CACHE_LIMIT:
                memo.clear()
            memo[names] = hit
        return hit

    def _done(self, pos: _Pos) -> int:
        return pos.steps + (1 if pos.phase == "arg_or_verb" else 0)

    def _starts(self, pos: _Pos, scene: frozenset[str]) -> tuple[list[tuple[str, _Node, frozenset[str]]], bool]:
        """The tries a new element may start in (with the names allowed there), and whether
        the end is allowed."""
        out: list[tuple[str, _Node, frozenset[str]]] = []
        if pos.phase in ("arg", "arg_or_verb"):
            trie = "arg0" if pos.n_args == 0 else "argN"
            out.append((trie, self._arg_trie(trie, scene),
                        self._leaves(self._arg_names(pos, scene))))
        done = self._done(pos)
        capped = self.max_steps is not None and done >= self.max_steps
        if pos.phase in ("verb", "arg_or_verb") and not capped:
            trie = "verb0" if done == 0 else "verbN"
            out.append((trie, self._verb_trie(trie), self._verb_names(pos)))
        end = pos.phase != "arg" and (capped or done >= self.min_steps)
        return out, end

    def _finish(self, pos: _Pos, trie: str, leaf: str) -> _Pos:
        """The step state after the element ``leaf`` of ``trie`` is complete."""
        if trie.startswith("verb"):
            reached = pos.reached | set(pos.step_objects)
            steps = pos.steps + (1 if pos.phase == "arg_or_verb" else 0)
            arity = self.verbs[leaf]
            free = self.navigation is None or leaf in self.navigation
            if max(arity) == 0:
                return _Pos("verb", steps + 1, 0, arity, free, reached)
            return _Pos("arg", steps, 0, arity, free, reached)
        name = leaf.split("\0", 1)[0]
        n_args, objs = pos.n_args + 1, (*pos.step_objects, name)
        if n_args >= max(pos.arity):
            return _Pos("verb", pos.steps + 1, 0, pos.arity, pos.free, pos.reached, objs)
        phase = "arg_or_verb" if n_args in pos.arity else "arg"
        return _Pos(phase, pos.steps, n_args, pos.arity, pos.free, pos.reached, objs)

    def _options(self, alts: tuple[_Pos, ...], scene: frozenset[str]) -> tuple[dict[int, list[_Pos]], bool]:
        """Next token -> the positions it leads to; and whether the end is allowed."""
        nxt: dict[int, list[_Pos]] = {}
        end = False
        for pos in alts:
            if pos.ended:
                end = True
                continue
            if pos.node is not None:
                allowed_names = self._node_names(pos, scene)
                for tok, child in pos.node.children.items():
                    if not child.names.isdisjoint(allowed_names):
                        nxt.setdefault(tok, []).append(self._enter(pos, pos.trie, child))
                continue
            starts, can_end = self._starts(pos, scene)
            end = end or can_end
            for trie, root, names in starts:
                for tok, child in root.children.items():
                    if not child.names.isdisjoint(names):
                        base = _Pos(pos.phase, pos.steps, pos.n_args, pos.arity, pos.free,
                                    pos.reached, pos.step_objects, None, trie)
                        nxt.setdefault(tok, []).append(self._enter(base, trie, child))
        return nxt, end

    def _node_names(self, pos: _Pos, scene: frozenset[str]) -> frozenset[str]:
        if pos.trie.startswith("verb"):
            return self._verb_names(pos)
        return self._leaves(self._arg_names(pos, scene))

    @staticmethod
    def _enter(pos: _Pos, trie: str, child: _Node) -> _Pos:
        """``pos`` moved into trie node ``child`` (:meth:`_expand` adds the finished element
        when ``child`` ends one)."""
        return _Pos(pos.phase, pos.steps, pos.n_args, pos.arity, pos.free, pos.reached,
                    pos.step_objects, child, trie)

    def _expand(self, pos: _Pos, scene: frozenset[str]) -> tuple[_Pos, ...]:
        """A position inside an element, plus the finished element when the node is a leaf
        whose element is allowed."""
        if pos.node is None or pos.node.leaf is None:
            return (pos,)
        leaf = pos.node.leaf
        if leaf not in self._node_names(pos, scene):
            return (pos,) if pos.node.children else ()
        done = self._finish(pos, pos.trie, leaf)
        return ((pos, done) if pos.node.children else (done,))

    def _state(self, generated: Sequence[int], scene: frozenset[str]) -> tuple[_Pos, ...]:
        states: dict[Any, tuple[_Pos, ...]] = self._cache.setdefault("states", {})
        generated = tuple(generated)
        key = (scene, generated)
        hit = states.get(key)
        if hit is not None:
            out: tuple[_Pos, ...] = hit
            return out
        if not generated:
            alts: tuple[_Pos, ...] = (_Pos("verb"),)
        else:
            alts = self._state(generated[:-1], scene)
            tok = generated[-1]
            if tok == self.eos_id:
                alts = (_Pos("verb", ended=True),)
            elif tok not in self.skip:
                options, _ = self._options_at(tuple(generated[:-1]), scene)
                if tok in options:  # else an off-grammar token: keep the state
                    alts = tuple(p for pos in options[tok] for p in self._expand(pos, scene))
        if len(states) > _CACHE_LIMIT:
            states.clear()
        states[key] = alts
        return alts

    def allowed_tokens(self, generated: Sequence[int], scene: Any = None) -> tuple[set[int], bool]:
        """(token ids allowed after ``generated``, whether the end is allowed)."""
        names = self._scene(scene)
        options, end = self._options_at(tuple(generated), names)
        return set(options), end

    def _options_at(self, generated: tuple[int, ...], scene: frozenset[str]
                    ) -> tuple[dict[int, list[_Pos]], bool]:
        """:meth:`_options` of the state after ``generated``, memoised: each decoding step
        asks for the prefix's options (the mask) and then the next state needs them again."""
        memo: dict[Any, tuple[dict[int, list[_Pos]], bool]] = self._cache.setdefault(
            "options", {})
        key = (scene, generated)
        hit = memo.get(key)
        if hit is None:
            hit = self._options(self._state(generated, scene), scene)
            if len(memo) > _CACHE_LIMIT:
                memo.clear()
            memo[key] = hit
        return hit

    def allowed_mask(self, generated: Sequence[int], objects: Any = None) -> torch.Tensor:
        """Boolean mask (``vocab_size``) of the tokens allowed after ``generated``."""
        import torch

        toks, end = self.allowed_tokens(generated, objects)
        mask = torch.zeros(self.vocab_size, dtype=torch.bool)
        idx = [t for t in toks if t < self.vocab_size] + ([self.eos_id] if end else [])
        if idx:
            mask[idx] = True
        return mask

    def sequence_masks(self, sequences: torch.Tensor, objects: Sequence[Any]) -> torch.Tensor:
        """Masks for teacher-forced scoring: ``[B, T-1, V]``, row ``t`` allows ``seq[t+1]``."""
        import torch

        rows, length = sequences.shape
        per = max(1, rows // max(1, len(objects)))
        out = torch.ones(rows, max(0, length - 1), self.vocab_size, dtype=torch.bool)
        for r, seq in enumerate(sequences.tolist()):
            obj = objects[min(r // per, len(objects) - 1)] if objects else None
            for t in range(length - 1):
                out[r, t] = self.allowed_mask(seq[1 : t + 1], obj)
        return out

    def check_targets(self, targets: Iterable[str]) -> list[str]:
        """Targets the grammar cannot produce token for token (the tokenization of the whole
        program differs from the elements' pieces, or an element is not allowed)."""
        bad = []
        for text in targets:
            toks = self._encode(text)
            for t in range(len(toks) + 1):
                allowed, end = self.allowed_tokens(toks[:t], SceneObjects(None))
                ok = end if t == len(toks) else toks[t] in allowed
                if not ok:
                    bad.append(text)
                    break
        return bad
