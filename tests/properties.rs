//! Properties checked on many generated inputs (proptest): the control protocol's frames and
//! the config parser take anything without panicking, and what they accept comes back
//! unchanged.

mod common;

use std::path::Path;

use proptest::prelude::*;

use itsdem::config::{Config, ConfigError};
use itsdem::protocol::{decode, encode, ClientMessage, Connection, ServerMessage};

fn client_message() -> impl Strategy<Value = ClientMessage> {
    prop_oneof![
        (any::<u32>(), ".{0,40}")
            .prop_map(|(protocol, client)| ClientMessage::Hello { protocol, client }),
        Just(ClientMessage::Status),
        (any::<u32>(), any::<u32>()).prop_map(|(interval_ms, crack_map_every)| {
            ClientMessage::Subscribe {
                interval_ms,
                crack_map_every,
            }
        }),
        Just(ClientMessage::CrackMap),
        Just(ClientMessage::Pause),
        Just(ClientMessage::Continue),
        Just(ClientMessage::Save),
        Just(ClientMessage::Stop),
    ]
}

fn server_message() -> impl Strategy<Value = ServerMessage> {
    prop_oneof![
        (any::<u32>(), ".{0,20}", ".{0,64}").prop_map(|(protocol, version, run)| {
            ServerMessage::Hello {
                protocol,
                version,
                run,
            }
        }),
        ".{0,200}".prop_map(|message| ServerMessage::Done { message }),
        ".{0,200}".prop_map(|message| ServerMessage::Error { message }),
    ]
}

/// Sends `messages` one way through a pair of connected sockets and returns what arrived.
fn through_a_socket(messages: &[ClientMessage]) -> Vec<ClientMessage> {
    let runtime = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .unwrap();
    runtime.block_on(async {
        let (a, b) = tokio::net::UnixStream::pair().unwrap();
        let (mut sender, mut receiver) = (Connection::new(a), Connection::new(b));
        let send = async {
            for m in messages {
                sender.send(m).await.unwrap();
            }
            sender.close().await.unwrap();
        };
        let receive = async {
            let mut got = Vec::new();
            while let Some(m) = receiver.receive::<ClientMessage>().await {
                got.push(m.unwrap());
            }
            got
        };
        tokio::join!(send, receive).1
    })
}

proptest! {
    // Failures are shown with their smallest input; no regression files are written.
    #![proptest_config(ProptestConfig { failure_persistence: None, ..ProptestConfig::default() })]

    #[test]
    fn any_bytes_decode_to_a_message_or_an_error(bytes in proptest::collection::vec(any::<u8>(), 0..256)) {
        let _ = decode::<ClientMessage>(&bytes);
        let _ = decode::<ServerMessage>(&bytes);
    }

    #[test]
    fn messages_come_back_as_they_were_sent(
        client in client_message(),
        server in server_message(),
    ) {
        let bytes = encode(&client).unwrap();
        prop_assert_eq!(decode::<ClientMessage>(&bytes), Ok(client));
        let bytes = encode(&server).unwrap();
        prop_assert_eq!(decode::<ServerMessage>(&bytes), Ok(server));
    }

    #[test]
    fn a_message_with_bytes_after_it_is_refused(client in client_message(), extra in 1..16usize) {
        let mut bytes = encode(&client).unwrap();
        bytes.extend(std::iter::repeat_n(0u8, extra));
        let error = decode::<ClientMessage>(&bytes).unwrap_err();
        prop_assert!(error.contains("trailing"), "{}", error);
    }

    #[test]
    fn frames_through_a_socket_arrive_whole_and_in_order(
        messages in proptest::collection::vec(client_message(), 0..20),
    ) {
        prop_assert_eq!(through_a_socket(&messages), messages);
    }

    #[test]
    fn any_text_parses_to_a_config_or_an_error_naming_the_file(text in "\\PC{0,300}") {
        if let Err(e) = Config::from_toml(&text, Path::new("any.toml")) {
            prop_assert!(e.to_string().contains("any.toml"), "{}", e);
        }
    }

    #[test]
    fn a_number_changed_in_the_smoke_config_is_taken_or_refused_by_name(
        line in 0usize..200,
        value in prop_oneof![any::<f64>(), -1e3..1e3f64, Just(0.0)],
    ) {
        let text = std::fs::read_to_string(common::repo_path("configs/smoke.toml")).unwrap();
        let lines: Vec<&str> = text.lines().collect();
        // The numeric `key = value` lines, one of which gets the new value.
        let numeric: Vec<usize> = (0..lines.len())
            .filter(|&k| {
                lines[k].split_once('=').is_some_and(|(key, v)| {
                    !key.trim_start().starts_with('#')
                        && v.split('#').next().unwrap().trim().parse::<f64>().is_ok()
                })
            })
            .collect();
        let k = numeric[line % numeric.len()];
        let key = lines[k].split_once('=').unwrap().0.trim().to_string();
        let changed: Vec<String> = lines
            .iter()
            .enumerate()
            .map(|(j, l)| if j == k { format!("{key} = {value:?}") } else { l.to_string() })
            .collect();
        match Config::from_toml(&changed.join("\n"), Path::new("changed.toml")) {
            Ok(config) => {
                // What is accepted survives a trip through TOML unchanged.
                let again = Config::from_toml(&config.to_toml(), Path::new("again.toml")).unwrap();
                prop_assert_eq!(again.hash(), config.hash());
            }
            // A value out of range is refused by the field it breaks (its own, or one whose
            // limit depends on it); one of the wrong type by the parser, at its key.
            Err(ConfigError::Invalid { path, field, problem }) => {
                prop_assert_eq!(path, Path::new("changed.toml"));
                prop_assert!(!field.is_empty() && !problem.is_empty());
            }
            Err(ConfigError::Parse { path, message }) => {
                prop_assert_eq!(path, Path::new("changed.toml"));
                prop_assert!(
                    message.contains(&key) || message.contains("invalid type"),
                    "{}: {}", key, message
                );
            }
            Err(other) => prop_assert!(false, "{}", other),
        }
    }
}
