//! The token check every request passes when the studio has a token.

use axum::extract::{Request, State};
use axum::http::{StatusCode, header};
use axum::middleware::Next;
use axum::response::{IntoResponse, Response};

/// The token a request carries: `Authorization: Bearer T`, or `token=T` in the query (event
/// streams and download links cannot set headers).
pub fn carried_token(req: &Request) -> Option<String> {
    if let Some(v) = req.headers().get(header::AUTHORIZATION)
        && let Ok(v) = v.to_str()
        && let Some(t) = v.strip_prefix("Bearer ")
    {
        return Some(t.trim().to_string());
    }
    req.uri().query().and_then(|q| {
        q.split('&')
            .find_map(|kv| kv.strip_prefix("token="))
            .map(str::to_string)
    })
}

/// Constant-time comparison (no early exit on the first differing byte).
fn same(a: &str, b: &str) -> bool {
    a.len() == b.len() && a.bytes().zip(b.bytes()).fold(0u8, |d, (x, y)| d | (x ^ y)) == 0
}

/// Middleware: 401 unless the request carries the token (when one is set).
pub async fn require_token(
    State(token): State<Option<std::sync::Arc<str>>>,
    req: Request,
    next: Next,
) -> Response {
    match &token {
        None => next.run(req).await,
        Some(t) if carried_token(&req).is_some_and(|c| same(&c, t)) => next.run(req).await,
        Some(_) => (
            StatusCode::UNAUTHORIZED,
            [(header::WWW_AUTHENTICATE, "Bearer")],
            "401: this studio needs its token (open the URL it printed, with ?token=…)",
        )
            .into_response(),
    }
}
