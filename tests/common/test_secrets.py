from services.common.secrets import describe, secret


def test_environment_then_file_then_secrets_dir(tmp_path, monkeypatch):
    monkeypatch.setenv("ELDERCARE_SECRETS_DIR", str(tmp_path))
    for var in ("ELDERCARE_API_TOKEN", "ELDERCARE_API_TOKEN_FILE"):
        monkeypatch.delenv(var, raising=False)
    assert secret("api_token") is None and describe("api_token") == "not set"
    (tmp_path / "api_token").write_text("from-dir\n")
    assert secret("api_token") == "from-dir"
    f = tmp_path / "other"
    f.write_text("from-file")
    monkeypatch.setenv("ELDERCARE_API_TOKEN_FILE", str(f))
    assert secret("api_token") == "from-file"
    monkeypatch.setenv("ELDERCARE_API_TOKEN", "from-env")
    assert secret("api_token") == "from-env"
    assert describe("api_token") == "environment ELDERCARE_API_TOKEN"  # never the value


def test_twilio_standard_variables_are_honoured(monkeypatch, tmp_path):
    monkeypatch.setenv("ELDERCARE_SECRETS_DIR", str(tmp_path))
    monkeypatch.delenv("ELDERCARE_TWILIO_AUTH_TOKEN", raising=False)
    monkeypatch.setenv("TWILIO_AUTH_TOKEN", "tok")
    assert secret("twilio_auth_token") == "tok"
