//! The HTTP routes: the page, the JSON API, the exports and the WebSocket.
//!
//! Every request body is JSON (any content type), at most the configured limit; every
//! error is a 4xx/5xx status with `{"error": "<message>"}` (see
//! [`ServerError::status`]), and the server keeps serving.

use std::sync::Arc;

use axum::Router;
use axum::body::Bytes;
use axum::extract::ws::{Message, WebSocket, WebSocketUpgrade};
use axum::extract::{DefaultBodyLimit, FromRequest, RawQuery, Request, State};
use axum::http::{HeaderValue, Method, StatusCode, Uri, header};
use axum::response::{IntoResponse, Response};
use axum::routing::{get, post};
use serde::Deserialize;
use serde::de::DeserializeOwned;
use serde_json::{Value, json};

use crate::ServerError;
use crate::assets;
use crate::live::{Live, Settings};
use crate::server::{Model, Shared};

type App = Arc<Shared>;

/// The router of the server.
pub(crate) fn router(shared: App) -> Router {
    let limit = shared.body_limit;
    Router::new()
        .route("/", get(assets::index))
        .route("/viewer.js", get(assets::script))
        .route("/viewer.css", get(assets::style))
        .route("/favicon.svg", get(assets::icon))
        .route("/api/state", get(get_state))
        .route("/api/field", get(get_field))
        .route("/api/field.bin", get(get_field_bin))
        .route("/api/reach", get(get_reach))
        .route("/api/plan.csv", get(get_plan))
        .route("/api/scenario.json", get(get_scenario))
        .route("/api/scenario.toml", get(get_scenario_toml))
        .route("/api/map.csv", get(get_map))
        .route("/api/ws", get(websocket))
        .route("/api/target", post(post_target))
        .route("/api/walls", post(post_walls))
        .route("/api/control", post(post_control))
        .route("/api/policy", post(post_policy))
        .route("/api/settings", post(post_settings))
        .route("/api/spawn", post(post_spawn))
        .fallback(not_found)
        .method_not_allowed_fallback(not_allowed)
        .layer(DefaultBodyLimit::max(limit))
        .with_state(shared)
}

impl IntoResponse for ServerError {
    fn into_response(self) -> Response {
        let status = StatusCode::from_u16(self.status()).unwrap_or(StatusCode::BAD_REQUEST);
        json_response(status, &json!({ "error": self.to_string() }))
    }
}

fn json_response(status: StatusCode, value: &Value) -> Response {
    (
        status,
        [(
            header::CONTENT_TYPE,
            HeaderValue::from_static("application/json"),
        )],
        value.to_string(),
    )
        .into_response()
}

/// A JSON request body: malformed JSON, a wrong type or an unknown key is a 400 whose
/// message names the key; a body over the limit a 413.
struct JsonBody<T>(T);

impl<T: DeserializeOwned> FromRequest<App> for JsonBody<T> {
    type Rejection = ServerError;

    async fn from_request(req: Request, state: &App) -> Result<Self, Self::Rejection> {
        let limit = state.body_limit;
        let bytes = Bytes::from_request(req, state).await.map_err(|r| {
            if r.status() == StatusCode::PAYLOAD_TOO_LARGE {
                ServerError::TooLarge { limit }
            } else {
                ServerError::BadRequest(format!("cannot read the request body: {}", r.body_text()))
            }
        })?;
        parse_json(&bytes).map(JsonBody)
    }
}

fn parse_json<T: DeserializeOwned>(bytes: &[u8]) -> Result<T, ServerError> {
    if bytes.iter().all(u8::is_ascii_whitespace) {
        return Err(ServerError::BadRequest(
            "the request body is empty: expected a JSON object".into(),
        ));
    }
    let mut de = serde_json::Deserializer::from_slice(bytes);
    let value: T = serde_path_to_error::deserialize(&mut de).map_err(|e| {
        let path = e.path().to_string();
        let inner = e.into_inner();
        if path == "." || path.is_empty() {
            ServerError::BadRequest(format!("bad JSON: {inner}"))
        } else {
            ServerError::BadRequest(format!("bad JSON at '{path}': {inner}"))
        }
    })?;
    de.end()
        .map_err(|e| ServerError::BadRequest(format!("bad JSON: {e}")))?;
    Ok(value)
}

/// Run `f` on the model off the async workers (a solve takes a while), then send a
/// frame when it changed something.
async fn with_model<T: Send + 'static>(
    app: &App,
    publish: bool,
    f: impl FnOnce(&mut Model) -> Result<T, ServerError> + Send + 'static,
) -> Result<T, ServerError> {
    let shared = Arc::clone(app);
    tokio::task::spawn_blocking(move || {
        let mut model = shared.lock();
        let out = f(&mut model)?;
        if publish {
            shared.publish(&model);
        }
        Ok(out)
    })
    .await
    .map_err(|e| ServerError::Internal(format!("the request's work ended: {e}")))?
}

/// Change the live run with `f`; a read-only viewer refuses.
async fn with_live<T: Send + 'static>(
    app: &App,
    f: impl FnOnce(&mut Live) -> Result<T, ServerError> + Send + 'static,
) -> Result<T, ServerError> {
    with_model(app, true, move |model| match model {
        Model::Live(live) => f(live),
        Model::Watch(_) => Err(ServerError::ReadOnly),
    })
    .await
}

fn state_value(model: &Model, positions: bool) -> Value {
    serde_json::to_value(model.state(positions)).unwrap_or(Value::Null)
}

/// `?positions=false` (or `0`, `no`) leaves the positions out.
fn wants_positions(query: Option<&str>) -> bool {
    query.is_none_or(|q| {
        !q.split('&')
            .any(|kv| matches!(kv, "positions=false" | "positions=0" | "positions=no"))
    })
}

async fn get_state(State(app): State<App>, RawQuery(query): RawQuery) -> Response {
    let positions = wants_positions(query.as_deref());
    match with_model(&app, false, move |m| Ok(state_value(m, positions))).await {
        Ok(v) => json_response(StatusCode::OK, &v),
        Err(e) => e.into_response(),
    }
}

async fn get_field(State(app): State<App>) -> Response {
    let shared = Arc::clone(&app);
    match tokio::task::spawn_blocking(move || shared.picture()).await {
        Ok(p) => json_response(StatusCode::OK, &p.meta),
        Err(e) => ServerError::Internal(e.to_string()).into_response(),
    }
}

async fn get_field_bin(State(app): State<App>) -> Response {
    let shared = Arc::clone(&app);
    match tokio::task::spawn_blocking(move || shared.picture()).await {
        Ok(p) => (
            [(
                header::CONTENT_TYPE,
                HeaderValue::from_static("application/octet-stream"),
            )],
            p.binary.clone(),
        )
            .into_response(),
        Err(e) => ServerError::Internal(e.to_string()).into_response(),
    }
}

async fn get_reach(State(app): State<App>) -> Response {
    match with_model(&app, false, |m| Ok(m.reach())).await {
        Ok(v) => json_response(StatusCode::OK, &v),
        Err(e) => e.into_response(),
    }
}

fn download(content_type: &'static str, name: &str, body: String) -> Response {
    let disposition = HeaderValue::from_str(&format!("attachment; filename=\"{name}\""))
        .unwrap_or(HeaderValue::from_static("attachment"));
    (
        [
            (header::CONTENT_TYPE, HeaderValue::from_static(content_type)),
            (header::CONTENT_DISPOSITION, disposition),
        ],
        body,
    )
        .into_response()
}

async fn get_plan(State(app): State<App>) -> Response {
    let out = with_model(&app, false, |m| match m {
        Model::Live(l) => Ok(l.plan_csv()),
        Model::Watch(_) => Err(ServerError::ReadOnly),
    })
    .await;
    match out {
        Ok(text) => download("text/csv", "plan.csv", text),
        Err(e) => e.into_response(),
    }
}

async fn get_scenario(State(app): State<App>) -> Response {
    let out = with_model(&app, false, |m| match m {
        Model::Live(l) => Ok(l.scenario_json()),
        Model::Watch(_) => Err(ServerError::ReadOnly),
    })
    .await;
    match out {
        Ok(v) => {
            let text = serde_json::to_string_pretty(&v).unwrap_or_default();
            download("application/json", "scenario.json", text + "\n")
        }
        Err(e) => e.into_response(),
    }
}

async fn get_scenario_toml(State(app): State<App>) -> Response {
    let out = with_model(&app, false, |m| match m {
        Model::Live(l) => l.scenario_toml(),
        Model::Watch(_) => Err(ServerError::ReadOnly),
    })
    .await;
    match out {
        Ok(text) => download("application/toml", "scenario.toml", text),
        Err(e) => e.into_response(),
    }
}

async fn get_map(State(app): State<App>) -> Response {
    let out = with_model(&app, false, |m| match m {
        Model::Live(l) => Ok((l.map_file_name(), l.map_csv())),
        Model::Watch(_) => Err(ServerError::ReadOnly),
    })
    .await;
    match out {
        Ok((name, text)) => download("text/csv", &name, text),
        Err(e) => e.into_response(),
    }
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct TargetRequest {
    target: [f64; 2],
    #[serde(default)]
    target_radius: Option<f64>,
}

async fn post_target(
    State(app): State<App>,
    JsonBody(req): JsonBody<TargetRequest>,
) -> Result<Response, ServerError> {
    let v = with_live(&app, move |live| {
        let r = live.set_target(req.target, req.target_radius)?;
        let mut v = serde_json::to_value(r).unwrap_or(Value::Null);
        if let Some(m) = v.as_object_mut() {
            let t = live.field().target();
            m.insert("target".into(), json!(t.position));
            m.insert("target_radius".into(), json!(t.radius));
        }
        Ok(v)
    })
    .await?;
    Ok(json_response(StatusCode::OK, &v))
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct WallsRequest {
    #[serde(default)]
    add: Vec<[f64; 4]>,
    #[serde(default)]
    remove: Vec<[f64; 4]>,
}

async fn post_walls(
    State(app): State<App>,
    JsonBody(req): JsonBody<WallsRequest>,
) -> Result<Response, ServerError> {
    let v = with_live(&app, move |live| {
        let e = live.edit_walls(&req.add, &req.remove)?;
        Ok(serde_json::to_value(e).unwrap_or(Value::Null))
    })
    .await?;
    Ok(json_response(StatusCode::OK, &v))
}

#[derive(Debug, Deserialize)]
#[serde(rename_all = "lowercase")]
enum Action {
    Play,
    Pause,
    Step,
    Reset,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct ControlRequest {
    action: Action,
    /// Steps of a `step` action (default 1).
    #[serde(default)]
    steps: Option<usize>,
}

async fn post_control(
    State(app): State<App>,
    JsonBody(req): JsonBody<ControlRequest>,
) -> Result<Response, ServerError> {
    if req.steps.is_some() && !matches!(req.action, Action::Step) {
        return Err(ServerError::BadRequest(
            "'steps' goes only with the action \"step\"".into(),
        ));
    }
    let v = with_live(&app, move |live| {
        let mut taken = None;
        match req.action {
            Action::Play => live.set_running(true),
            Action::Pause => live.set_running(false),
            Action::Step => taken = Some(live.step_n(req.steps.unwrap_or(1))?),
            Action::Reset => live.reset()?,
        }
        let mut v = serde_json::to_value(live.state(false)).unwrap_or(Value::Null);
        if let (Some(n), Some(m)) = (taken, v.as_object_mut()) {
            m.insert("steps_taken".into(), json!(n));
        }
        Ok(v)
    })
    .await?;
    Ok(json_response(StatusCode::OK, &v))
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct PolicyRequest {
    name: String,
}

async fn post_policy(
    State(app): State<App>,
    JsonBody(req): JsonBody<PolicyRequest>,
) -> Result<Response, ServerError> {
    let v = with_live(&app, move |live| {
        live.set_policy(&req.name)?;
        Ok(serde_json::to_value(live.state(false)).unwrap_or(Value::Null))
    })
    .await?;
    Ok(json_response(StatusCode::OK, &v))
}

async fn post_settings(
    State(app): State<App>,
    JsonBody(req): JsonBody<Settings>,
) -> Result<Response, ServerError> {
    let v = with_live(&app, move |live| {
        live.apply(&req)?;
        Ok(serde_json::to_value(live.state(false)).unwrap_or(Value::Null))
    })
    .await?;
    Ok(json_response(StatusCode::OK, &v))
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct SpawnRequest {
    #[serde(default)]
    count: Option<usize>,
    #[serde(default)]
    regions: Option<Vec<[f64; 4]>>,
    #[serde(default)]
    seed: Option<u64>,
}

async fn post_spawn(
    State(app): State<App>,
    JsonBody(req): JsonBody<SpawnRequest>,
) -> Result<Response, ServerError> {
    let v = with_live(&app, move |live| {
        live.respawn(req.count, req.regions, req.seed)?;
        Ok(serde_json::to_value(live.state(false)).unwrap_or(Value::Null))
    })
    .await?;
    Ok(json_response(StatusCode::OK, &v))
}

async fn websocket(State(app): State<App>, ws: WebSocketUpgrade) -> Response {
    ws.on_upgrade(move |socket| stream_frames(socket, app))
}

/// Send every new frame (the latest one: a slow page skips frames rather than
/// falling behind) until the page closes the socket or the server stops.
async fn stream_frames(mut socket: WebSocket, app: App) {
    let mut frames = app.frames();
    let mut closing = app.closing.subscribe();
    let first = frames.borrow_and_update().clone();
    if socket.send(Message::Binary(first)).await.is_err() {
        return;
    }
    loop {
        tokio::select! {
            changed = frames.changed() => {
                if changed.is_err() {
                    break;
                }
                let frame = frames.borrow_and_update().clone();
                if socket.send(Message::Binary(frame)).await.is_err() {
                    break;
                }
            }
            msg = socket.recv() => match msg {
                None | Some(Err(_)) | Some(Ok(Message::Close(_))) => break,
                Some(Ok(_)) => {}
            },
            _ = closing.changed() => {
                let _ = socket.send(Message::Close(None)).await;
                break;
            }
        }
    }
}

async fn not_found(uri: Uri) -> ServerError {
    ServerError::NotFound(uri.path().to_string())
}

async fn not_allowed(method: Method, uri: Uri) -> ServerError {
    ServerError::MethodNotAllowed {
        method: method.to_string(),
        path: uri.path().to_string(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn json_errors_name_the_key() {
        let e = parse_json::<TargetRequest>(br#"{"target": [1]}"#).unwrap_err();
        assert!(e.to_string().contains("'target'"), "{e}");
        let e = parse_json::<TargetRequest>(br#"{"target": [1, 2], "x": 1}"#).unwrap_err();
        assert!(e.to_string().contains("unknown field `x`"), "{e}");
        let e = parse_json::<ControlRequest>(br#"{"action": "jump"}"#).unwrap_err();
        assert!(e.to_string().contains("unknown variant `jump`"), "{e}");
        let e = parse_json::<ControlRequest>(b"  ").unwrap_err();
        assert!(e.to_string().contains("empty"), "{e}");
        let e = parse_json::<ControlRequest>(br#"{"action": "play"} x"#).unwrap_err();
        assert_eq!(e.status(), 400);
        assert!(parse_json::<WallsRequest>(b"{}").is_ok());
    }

    #[test]
    fn positions_query() {
        assert!(wants_positions(None));
        assert!(wants_positions(Some("x=1")));
        assert!(!wants_positions(Some("positions=false")));
        assert!(!wants_positions(Some("a=b&positions=0")));
    }
}
