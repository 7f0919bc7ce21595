"""The fixed-point back end's statement list (codegen/emit/fixed/stmt.py): the printer's C text of
hand-built statements, spelled out by hand from C's syntax; the passes on small hand-built lists."""
from __future__ import annotations

from quadgen.codegen.emit.fixed import cost
from quadgen.codegen.emit.fixed.backend import _early_stores, _unchanged
from quadgen.codegen.emit.fixed.ops import _single_operand_widenings
from quadgen.codegen.emit.fixed.stmt import (Assign, BinOp, Call, Cast, Elem, If, Let, Lit, Name, Neg, Paren, Select, Shift,
                                             c_lines)

V = Name


def let(dest, expr, ctype="int32_t"):
    return Let(dest, ctype, expr)


def hi15(x):
    return Call("QG_HI15", (x,))


def mul(a, b):
    return Call("qg_mul", (a, b))


def test_printer_spells_each_construct_as_c():
    m, k = V("qg_m4"), V("qg_k4")
    stmts = [
        let("v5", Paren(BinOp("+", Shift("asr", V("v3"), 2), Lit(-123, 32)))),
        let("t1", hi15(Elem("in0", 3)), "int16_t"),
        let("v7", Paren(Select(Paren(BinOp("<", V("t2"), V("t3"))), V("t2"), V("t3")))),
        let("v9", Cast("int16_t", Shift("asr", Neg(V("v2")), 3)), "int16_t"),
        let("v10", Paren(BinOp("-", Shift("shl16", V("v4"), 1), Lit(7))), "int16_t"),
        let("t6", Select(Paren(BinOp("&", V("t5"), Lit(1, suffix="u"))), Lit(0, 32), Paren(Neg(V("t4"))))),
        Let("qg_k4", "int8_t", Lit(0), const=False),
        If(BinOp("<", m, Lit(1 << 28, 32)), (Assign(m, Shift("shl", m, 2)), Assign(k, Lit(2), "+="))),
        Assign(Elem("out0", 1), Lit(-2 ** 31, 32)),
        Assign(Elem("out1", 0), Call("qg_mulk", (V("v5"), Lit(-3), Lit(32767)))),
    ]
    assert c_lines(stmts) == [
        "const int32_t v5 = (qg_asr(v3, 2) + -123L);",
        "const int16_t t1 = QG_HI15(in0[3]);",
        "const int32_t v7 = ((t2 < t3) ? t2 : t3);",
        "const int16_t v9 = (int16_t)qg_asr(-v2, 3);",
        "const int16_t v10 = (QG_SHL16(v4, 1) - 7);",
        "const int32_t t6 = (t5 & 1u) ? 0L : (-t4);",
        "int8_t qg_k4 = 0;",
        "if (qg_m4 < 268435456L) { qg_m4 = QG_SHL(qg_m4, 2); qg_k4 += 2; }",
        "out0[1] = (-2147483647L - 1);",
        "out1[0] = qg_mulk(v5, -3, 32767);",
    ]


def test_single_operand_widening_read_in_one_shift():
    """A kept value widened by k for its one 16 x 16 operand is read as QG_HI15_SHL(v, k) when
    k + 1 is a byte move or the byte trick (0, 6, 7 mod 8); any other k, a second reader, or a
    32-bit reader keeps the widened temp."""
    stmts = [let("t1", Shift("shl", V("v5"), 7)), let("v6", mul(hi15(V("t1")), Lit(123))),
             let("t2", Shift("shl", V("v7"), 2)), let("v8", mul(hi15(V("t2")), Lit(5))),
             let("t3", Shift("shl", V("v9"), 5)), let("v10", mul(hi15(V("t3")), hi15(V("t3")))),
             let("t4", Shift("shl", V("v11"), 15)), let("v12", Call("qg_mulf", (V("t4"), V("v6"))))]
    assert c_lines(_single_operand_widenings(stmts, set())) == [
        "const int32_t v6 = qg_mul(QG_HI15_SHL(v5, 7), 123);",
        "const int32_t t2 = QG_SHL(v7, 2);", "const int32_t v8 = qg_mul(QG_HI15(t2), 5);",
        "const int32_t t3 = QG_SHL(v9, 5);", "const int32_t v10 = qg_mul(QG_HI15(t3), QG_HI15(t3));",
        "const int32_t t4 = QG_SHL(v11, 15);", "const int32_t v12 = qg_mulf(t4, v6);"]


def test_table_read_widened_for_one_operand_is_read_in_one_shift_unless_it_is_an_output():
    """A table read widened into its signal's format (vN = QG_SHL(qg_lut(...), k)) whose one reader
    is a 16 x 16 operand goes into that operand as QG_HI15_SHL(qg_lut(...), k); an output's signal
    (stored after the body) or a table read with another k keeps its statement."""
    read = Call("qg_lut", (V("qg_lut0_sec"), Shift("asr", V("t8"), 5)))
    stmts = [let("v225", Shift("shl", read, 5)), let("v227", mul(hi15(V("v225")), hi15(V("v3")))),
             let("v230", Shift("shl", read, 4)), let("v231", mul(hi15(V("v230")), Lit(7)))]
    assert c_lines(_single_operand_widenings(stmts, set())) == [
        "const int32_t v227 = qg_mul(QG_HI15_SHL(qg_lut(qg_lut0_sec, qg_asr(t8, 5)), 5), QG_HI15(v3));",
        "const int32_t v230 = QG_SHL(qg_lut(qg_lut0_sec, qg_asr(t8, 5)), 4);",
        "const int32_t v231 = qg_mul(QG_HI15(v230), 7);"]
    assert _single_operand_widenings(stmts, {V("v225")}) == stmts


def test_in_place_memory_store_waits_for_the_last_read_of_its_element():
    """The attitude step updates the memory in place: a store into in2[k] goes after the last
    statement reading in2[k] (not just after its own operands), and an element stored as read is
    dropped."""
    stmts = [let("v1", BinOp("+", Elem("in2", 0), Elem("in0", 1))), let("v2", BinOp("+", V("v1"), Elem("in2", 1))),
             let("v3", mul(hi15(Elem("in2", 0)), Lit(3))), let("v4", BinOp("+", V("v3"), V("v2")))]
    stores = [Assign(Elem("in2", 0), V("v1")), Assign(Elem("in2", 1), Elem("in2", 1)), Assign(Elem("out0", 0), V("v2"))]
    kept = [st for st in stores if not _unchanged(st)]
    assert kept == [stores[0], stores[2]]
    assert c_lines(_early_stores(stmts, kept)) == [
        "const int32_t v1 = in2[0] + in0[1];", "const int32_t v2 = v1 + in2[1];", "out0[0] = v2;",
        "const int32_t v3 = qg_mul(QG_HI15(in2[0]), 3);", "in2[0] = v1;", "const int32_t v4 = v3 + v2;"]


def test_store_of_an_input_copy_goes_last_and_a_normalised_variable_counts_as_assigned():
    """A store reading no statement's name (an input copied) comes after the body; one reading a
    variable the normalisation assigns in an `if` goes after that `if`."""
    m = V("qg_m2")
    stmts = [Let("qg_m2", "int32_t", V("v1"), const=False),
             If(BinOp("<", m, Lit(1 << 29, 32)), (Assign(m, Shift("shl", m, 1)),)),
             let("v3", Paren(Neg(V("v1"))))]
    stores = [Assign(Elem("out0", 0), Shift("shl", Elem("in1", 2), 3)), Assign(Elem("out0", 1), m)]
    assert c_lines(_early_stores(stmts, stores)) == [
        "int32_t qg_m2 = v1;", "if (qg_m2 < 536870912L) { qg_m2 = QG_SHL(qg_m2, 1); }", "out0[1] = qg_m2;",
        "const int32_t v3 = (-v1);", "out0[0] = QG_SHL(in1[2], 3);"]


def test_cost_counts_helpers_shifts_and_adds_on_the_tree():
    """Two qg_mulk calls (70 each), a shift by 9 (one byte move, 2 cycles, and one single step, 4)
    and an int32 add (4): 150 cycles."""
    k1 = Call("qg_mulk", (V("v1"), Lit(12), Lit(34)))
    k2 = Call("qg_mulk", (V("v2"), Lit(-5), Lit(6)))
    stmts = [let("v3", Shift("asr", k1, 9)), let("v4", Paren(BinOp("+", V("v3"), k2)))]
    assert cost.estimate(stmts) == 2 * 70 + (2 + 4) + 4


def test_cost_of_adds_and_selects_follows_the_width_of_their_statement():
    """In a statement defining an int16 value an add is 2 cycles and a select 5; in an int32 one
    4 and 8. A 16-bit shift by 3 is three 2-cycle steps; by 10 a byte move (3) and two steps."""
    body = Paren(Select(Paren(BinOp("<", V("t1"), V("t2"))), Paren(BinOp("-", V("t1"), Lit(3))), V("t2")))
    assert cost.estimate([let("v1", body, "int16_t")]) == 2 + 5
    assert cost.estimate([let("v1", body)]) == 4 + 8
    assert cost.estimate([let("v2", Shift("asr16", V("v1"), 3), "int16_t")]) == 3 * 2
    assert cost.estimate([let("v2", Shift("shl16", V("v1"), 10), "int16_t")]) == 3 + 2 * 2


def test_cost_of_a_shift_inside_parenthesised_sums():
    """The counting the weights were fitted with: a shift of a parenthesised sum of shifts is not
    counted (its inner shifts are: by 2, 8 cycles; by 8, one byte move of 2), nor a shift of the
    same width inside the operand of a counted one (by 6: a byte move the other way and two steps
    back, 14 cycles); one of another width is."""
    sums = Shift("asr", Paren(BinOp("+", Shift("asr", V("a"), 2), Shift("shl", V("b"), 8))), 3)
    assert cost.estimate([let("v1", sums)]) == 8 + 2 + 4
    assert cost.estimate([let("v2", Shift("shl", Shift("asr", V("a"), 2), 6))]) == 14
    assert cost.estimate([let("v3", Shift("shl16", Cast("int16_t", Shift("asr", V("a"), 2)), 1), "int16_t")]) == 2 + 8


def test_cost_never_reads_the_printed_text(monkeypatch):
    """The estimate of a list is the same whatever the printer makes of it: printed with extra
    spaces (which moved the text-matching estimate), the text changes and the cost does not."""
    from quadgen.codegen.emit.fixed import stmt

    stmts = [let("v3", Shift("asr", Call("qg_mulk", (V("v1"), Lit(1), Lit(2))), 9)),
             let("v4", Paren(Select(Paren(BinOp("<", V("v3"), Lit(0))), Neg(V("v3")), BinOp("+", V("v3"), Lit(1)))))]
    before, text = cost.estimate(stmts), c_lines(stmts)
    printed = stmt.c_expr
    monkeypatch.setattr(stmt, "c_expr", lambda e: "  " + printed(e).replace(", ", " ,  ").replace(" ? ", "  ?  ") + " ")
    assert c_lines(stmts) != text
    assert cost.estimate(stmts) == before == 70 + (2 + 4) + 8 + 4
