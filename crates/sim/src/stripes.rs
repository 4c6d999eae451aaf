//! Stripe images whose centre per row is known exactly.
