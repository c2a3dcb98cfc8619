% The seed's fluent predicates, as a meta-interpreter: a reference for the tests
% (tests/rules/test_swi_oracle.py), run by SWI-Prolog, never by the package.
%
% From the seed ("Axiomatizing a Controller"):
%   assign(Fl, Val, T)   fluent Fl is assigned value Val at time T;
%   was(Fl, Val, T1, T)  Fl was assigned a value at time T1, and this was the
%                        latest time it was assigned a value before time T;
%   val(Fl, Val, T)      Fl was assigned value Val at time T, or Val was its
%                        value before time T.
%
% As the book's simulator runs axioms, the ticks are derived in turn: at tick
% T every assign(Fl, Val, T) that a clause proves is found by prove/3 and kept
% as history(Fl, Val, T), the same value once. Proving at tick T, assign and
% val at T prove the assign clauses at T themselves (so an assignment may
% depend on another one at the same tick), and everything before T is read
% from the history. Each fluent's values at T are proved once and kept
% (current/3), each value once as the history keeps it, so that a chain of
% fluents at one tick costs no more than its length. A program whose assignment at T depends on itself at T would loop
% here: the tests generate none.
%
% run(Module, Last) derives ticks 0..Last of the program loaded in Module and
% prints, for each tick and each fluent assigned then, a line
%     assigned(T, Fl, [Val, ...]).
% with the values in standard order.

:- module(fluents_reference, [run/2]).
:- dynamic history/3, current/3.

run(M, Last) :-
    retractall(history(_, _, _)),
    retractall(current(_, _, _)),
    forall(between(0, Last, T), tick(M, T)).

tick(M, T) :-
    findall(F, clause(M:assign(F, _, _), _), Assigned),
    sort(Assigned, Names),
    findall(F-V, (member(F, Names), assigned(M, F, V, T, T)), New),
    forall(member(F-V, New), keep(F, V, T)),
    findall(F, history(F, _, T), Fs),
    sort(Fs, Fluents),
    forall(member(F, Fluents),
           ( findall(V, history(F, V, T), Vs),
             msort(Vs, Sorted),
             write_canonical(assigned(T, F, Sorted)), write('.'), nl )).

keep(F, V, T) :- history(F, W, T), W == V, !.
keep(F, V, T) :- assertz(history(F, V, T)).

% prove(M, Goal, T): Goal holds for the program in module M, deriving tick T.
prove(_, true, _) :- !.
prove(M, (A, B), T) :- !, prove(M, A, T), prove(M, B, T).
prove(M, (A ; B), T) :- !, ( prove(M, A, T) ; prove(M, B, T) ).
prove(M, \+ A, T) :- !, \+ prove(M, A, T).
prove(M, assign(F, V, T1), T) :- !, assigned(M, F, V, T1, T).
prove(_, was(F, V, T1, T2), _) :- !, was(F, V, T1, T2).
prove(M, val(F, V, T1), T) :- !,
    (   assigned(M, F, _, T1, T)
    ->  assigned(M, F, V, T1, T)
    ;   was(F, V, _, T1)
    ).
prove(M, G, _) :- predicate_property(M:G, built_in), !, call(G).
prove(M, G, T) :- clause(M:G, Body), prove(M, Body, T).

% assigned(M, F, V, T1, T): F is assigned V at T1, seen while deriving tick T.
assigned(_, F, V, T1, T) :- T1 < T, !, history(F, V, T1).
assigned(M, F, V, T, T) :- values_at(M, F, T, Vs), member(V, Vs).

% values_at(M, F, T, Vs): Vs are the values F's clauses prove at T, proved once.
values_at(_, F, T, Vs) :- current(F, T, Vs), !.
values_at(M, F, T, Vs) :-
    findall(V, (clause(M:assign(F, V, T), Body), prove(M, Body, T)), All),
    list_to_set(All, Vs),
    assertz(current(F, T, Vs)).

% was(F, V, T1, T): T1 is the latest time before T that F was assigned, V a value then.
was(F, V, T1, T) :-
    aggregate_all(max(S), (history(F, _, S), S < T), Latest),
    T1 = Latest,
    history(F, V, T1).
