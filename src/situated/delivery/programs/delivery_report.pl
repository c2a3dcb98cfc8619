% ---------------------------------------------------------------------------
% SITUATED'S EXTENSION TO THE SEED'S TOP LAYER (not in the seed).
% What the top layer reports to the runner -- which location was just reached
% or given up on, and whether the plan is done -- and moving on to the next
% location when the middle layer gives up, as situated's Python top layer does.
% It goes with delivery_top.pl, whose rules it extends, but needs nothing from it.
% ---------------------------------------------------------------------------

:- input arrived/1, gave_up/1.
:- external at/2.
:- output reached/2, given_up/2, done/1.

next_leg(T) <- arrived(T).
next_leg(T) <- gave_up(T) ∧ ~ arrived(T).

% Giving up moves on exactly as arriving does in the seed's rules.
assign(goal_pos, Coords, T) <-
    gave_up(T) ∧ ~ arrived(T) ∧
    was(to_do, [goto(Loc)|_R], _T0, T) ∧
    at(Loc, Coords).
assign(to_do, R, T) <-
    gave_up(T) ∧ ~ arrived(T) ∧
    was(to_do, [_C|R], _T0, T).

% The name of the location being headed for, to say which one was reached.
assign(goal_loc, Loc, T) <- next_leg(T) ∧ was(to_do, [goto(Loc)|_R], _T0, T).

reached(Loc, T) <- arrived(T) ∧ was(goal_loc, Loc, _T0, T).
given_up(Loc, T) <- gave_up(T) ∧ ~ arrived(T) ∧ was(goal_loc, Loc, _T0, T).
done(T) <- next_leg(T) ∧ was(to_do, [], _T0, T).
